"""A scripted expert: closed-loop on positions, batched over arenas, for every achievable goal.

It reads only the ``Backend`` protocol arrays (agent, gripper, objects, held, object contacts), the objects' kinds
and the arenas' encoded goals, so it drives the kinematic and the physics backends alike:

- **Go**: drive to a point inside the zone (gripper open).
- **Grasp**: reach the nearest matching object with the gripper open; close when the next position touches it and
  no lower slot (which would win the grasp); keep it closed.
- **Grow**: pick the (target, supply) pair that grows (water for plants; food or water for animals) with the
  shortest trip, grasp the supply, bring it into contact with the target, then stop there. Anything else held is
  released first.

Kinematic backend (bodies pass through each other, a held object sits on the agent's centre): the supply is
reached straight on and its centre steered onto the target, as in the original.

Physics backend (``solid``: bodies block, a held object keeps the offset at which it was grasped):

- the supply is grasped **from behind**: the agent goes round it (and round every other object, with a clearance)
  to a staging point on the far side from the target, then straight in to a point just inside the contact rule, so
  the held supply leads and the agent trails behind it;
- the carried supply is steered round the other objects to a point just inside the contact rule in front of the
  target (it slows down there instead of ramming the target away);
- if the supply is held from the wrong side (the agent between supply and target, after an accidental grasp or a
  target that moved), it is released and grasped again from behind.

Obstacles are avoided by steering along the tangent of a disc inflated by the mover's radius and a clearance,
on the side away from the disc's centre (the other side when a wall closes that one). Arenas without an achievable
goal get a zero move with the gripper open.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from grammar.descriptions import zones_of
from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.envs.backend import in_contact
from imagine_phys.envs.playground import Playground
from imagine_phys.scene.arena import AGENT_SIZE, ARENA_HALF_WIDTH, MOVE_SCALE
from imagine_phys.scene.kinds import GROWS_WITH

#: Coordinates of the candidate points a Go target is chosen from (the one nearest the origin inside the zone).
ZONE_POINT_GRID = (-0.7, 0.0, 0.7)
#: Physics: free space kept between the mover and an object it goes round.
CLEARANCE = 0.04
#: Physics: distance of the staging point behind the supply, from the agent's surface to the supply's.
STAGE_GAP = 0.09
#: Physics: surface gap aimed at when grasping the supply or touching the target with it (inside the contact rule).
TOUCH_GAP = 0.005
#: Physics: half-angle of the cone behind the supply from which the agent goes straight in to grasp it.
CONE_DEG = 35.0
#: Physics: a supply held more than this angle away from the direction to the target is released and re-grasped.
REGRASP_DEG = 125.0
#: Physics: margin kept from the walls for staging points.
WALL_MARGIN = 0.01
#: Physics: staging directions tried, in order (degrees away from straight behind the supply).
STAGE_ANGLES_DEG = (0.0, 20.0, -20.0, 40.0, -40.0, 60.0, -60.0, 80.0, -80.0)
#: Physics: points sampled along an arc round an obstacle to see whether a wall closes it.
ARC_SAMPLES = 9


def zone_points(vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> np.ndarray:
    """(Z, 2): for each zone of ``vocabulary.zones`` a point well inside it (found with ``zones_of``)."""
    grid = sorted(itertools.product(ZONE_POINT_GRID, repeat=2), key=lambda p: (abs(p[0]) + abs(p[1]), p))
    return np.array([next(p for p in grid if zone in zones_of(*p)) for zone in vocabulary.zones])


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)


def _unit(v: np.ndarray) -> np.ndarray:
    """``v`` / |v| over the last axis (+x where |v| = 0)."""
    length = _norm(v)[..., None]
    return np.where(length > 1e-12, v / np.maximum(length, 1e-12), np.array([1.0, 0.0]))


def _rotate(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """``v`` (..., 2) rotated counter-clockwise by ``angle`` (...) radians."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([v[..., 0] * c - v[..., 1] * s, v[..., 0] * s + v[..., 1] * c], axis=-1)


def _limit(v: np.ndarray, length: float) -> np.ndarray:
    """``v`` (N, 2) shortened to at most ``length``."""
    return v * np.minimum(1.0, length / np.maximum(_norm(v), 1e-12))[:, None]


def route(pos: np.ndarray, goal: np.ndarray, centers: np.ndarray, radii: np.ndarray, active: np.ndarray,
          bound: float | np.ndarray, pass_radii: np.ndarray | None = None) -> np.ndarray:
    """Displacement (N, 2), at most one step long, from ``pos`` toward ``goal`` (N, 2) around discs ``centers``
    (N, M, 2) of ``radii`` (N, M) where ``active`` (N, M); ``bound`` (scalar or (N,)): how far the mover's centre
    may go from the arena's centre on each axis; ``pass_radii`` (N, M): the smaller radii at which a disc can still
    be passed (default ``radii``).

    A disc blocks when the segment to the goal crosses it and the goal is outside it. The nearest blocking disc is
    passed along its tangent, going round it the shorter way to the goal's bearing unless a wall closes that way
    at ``pass_radii`` and not the other (the choice is stable from step to step, so the mover does not dither)."""
    delta = goal - pos
    length = _norm(delta)
    e = _unit(delta)
    rel = centers - pos[:, None, :]
    dist = _norm(rel)
    along = np.einsum("nmc,nc->nm", rel, e)
    closest = np.clip(along, 0.0, length[:, None])
    miss = _norm(rel - closest[..., None] * e[:, None, :])
    goal_inside = _norm(centers - goal[:, None, :]) < radii
    blocks = active & ~goal_inside & (miss < radii) & (along > 0)
    straight = _limit(delta, MOVE_SCALE)
    if not blocks.any():
        return straight
    rows = np.arange(len(pos))
    first = np.argmin(np.where(blocks, dist - radii, np.inf), axis=1)
    c, r, d, rel_j = centers[rows, first], radii[rows, first], dist[rows, first], rel[rows, first]
    r_pass = r if pass_radii is None else pass_radii[rows, first]
    start = np.arctan2(-rel_j[:, 1], -rel_j[:, 0])  # bearing of the mover seen from the disc's centre
    to_goal = goal - c
    sweep = np.angle(np.exp(1j * (np.arctan2(to_goal[:, 1], to_goal[:, 0]) - start)))  # in (-pi, pi]
    other = sweep - np.where(sweep > 0, 2 * np.pi, -2 * np.pi)
    fractions = np.linspace(0.0, 1.0, ARC_SAMPLES)[None, :]
    limit = np.broadcast_to(np.asarray(bound, dtype=np.float64), (len(pos),))[:, None]

    def walled(arc: np.ndarray) -> np.ndarray:
        angles = start[:, None] + arc[:, None] * fractions
        x = c[:, 0, None] + r_pass[:, None] * np.cos(angles)
        y = c[:, 1, None] + r_pass[:, None] * np.sin(angles)
        return ((np.abs(x) > limit) | (np.abs(y) > limit)).any(axis=1)

    sweep = np.where(walled(sweep) & ~walled(other), other, sweep)
    outside = d > r
    tangent = np.where(outside, np.arcsin(np.clip(r / np.maximum(d, 1e-12), 0.0, 1.0)), math.radians(110.0))
    # going counter-clockwise round the centre is turning the direction to the centre clockwise, and vice versa
    detour = _rotate(_unit(rel_j), np.where(sweep > 0, -tangent, tangent)) * MOVE_SCALE
    blocked = blocks.any(axis=1)
    return np.where(blocked[:, None], detour, straight)


class ScriptedExpert:
    """Batched scripted controller: ``act(playground)`` returns actions (N, 3) for every arena's active goal."""

    def __init__(
        self, vocabulary: Vocabulary = DEFAULT_VOCABULARY, noise: float = 0.0, contact_margin: float = 0.0
    ) -> None:
        """``noise``: standard deviation of Gaussian noise added to the move (exploration for datasets);
        ``contact_margin``: extra distance at which the gripper closes (a physics agent cannot overlap objects;
        the backend's ``contact_margin`` is used when larger)."""
        self.vocabulary, self.noise, self.contact_margin = vocabulary, noise, contact_margin
        self.zone_points = zone_points(vocabulary)
        predicates = vocabulary.predicates
        self._go, self._grasp, self._grow = (predicates.index(p) for p in ("Go", "Grasp", "Grow"))

    def act(self, playground: Playground, rng: np.random.Generator | None = None) -> np.ndarray:
        """Actions (N, 3) for the playground's current state and goals (physics-aware on the physics backend)."""
        b, goals = playground.backend, playground.goals
        solid = b.solid
        margin = max(self.contact_margin, b.contact_margin)
        return self.actions(
            b.agent_pos, b.obj_pos, b.obj_size, b.held, playground.scene.kind, goals.predicate, goals.match,
            goals.zone, b.object_contacts(), rng, solid=solid, contact_margin=margin if solid else None,
        )

    def actions(
        self,
        agent_pos: np.ndarray,
        obj_pos: np.ndarray,
        obj_size: np.ndarray,
        held: np.ndarray,
        kind: np.ndarray,
        predicate: np.ndarray,
        match: np.ndarray,
        zone: np.ndarray,
        contacts: np.ndarray,
        rng: np.random.Generator | None = None,
        *,
        solid: bool = False,
        contact_margin: float | None = None,
    ) -> np.ndarray:
        """Actions (N, 3) from state arrays (backend layout) and encoded goals (``goal_check.ActiveGoals``);
        ``solid``: bodies block and a held object keeps its offset (the physics backend)."""
        margin = self.contact_margin if contact_margin is None else contact_margin
        n, k = obj_size.shape
        rows, slots = np.arange(n), np.arange(k)
        to_obj = obj_pos - agent_pos[:, None, :]
        dist = np.linalg.norm(to_obj, axis=2)
        holding = held >= 0
        held_slot = np.where(holding, held, 0)

        # Grasp: the held matching object, else the nearest matching one.
        held_matches = holding & match[rows, held_slot]
        grasp_target = np.where(held_matches, held_slot, np.argmin(np.where(match, dist, np.inf), axis=1))

        # Grow: the (target t, supply s) pair with the shortest trip agent -> s -> t (a held supply costs nothing).
        pair_ok = match[:, :, None] & GROWS_WITH[kind[:, :, None], kind[:, None, :]] & ~np.eye(k, dtype=bool)
        gap = np.linalg.norm(obj_pos[:, :, None, :] - obj_pos[:, None, :, :], axis=3)  # [n, t, s]
        to_supply = np.where(held[:, None] == slots, 0.0, dist)  # [n, s]
        cost = np.where(pair_ok, gap + to_supply[:, None, :], np.inf).reshape(n, k * k)
        best = np.argmin(cost, axis=1)
        can_grow = np.isfinite(cost[rows, best])
        grow_target, supply = best // k, best % k
        carrying = holding & (held == supply)
        arrived = contacts[rows, supply, grow_target]

        # What to reach and whether to grasp there.
        is_go, is_grasp = predicate == self._go, predicate == self._grasp
        is_grow = (predicate == self._grow) & can_grow
        reach_slot = np.where(is_grow & ~carrying, supply, np.where(is_grow, grow_target, grasp_target))
        # a carried supply is steered onto the target (kinematic: offset 0)
        carry_offset = np.where((is_grow & carrying)[:, None], obj_pos[rows, supply] - agent_pos, 0.0)
        goal_point = np.where(
            is_go[:, None], self.zone_points[np.maximum(zone, 0)], obj_pos[rows, reach_slot] - carry_offset
        )
        move = np.clip((goal_point - agent_pos) / MOVE_SCALE, -1.0, 1.0)
        wrong_hold = holding & ((is_grasp & ~held_matches) | (is_grow & ~carrying))
        grow_close = np.zeros(n, dtype=bool)
        if solid and is_grow.any():
            grow_move, grow_close, regrasp = self._solid_grow(
                agent_pos, obj_pos, obj_size, supply, grow_target, carrying, margin
            )
            move = np.where(is_grow[:, None], grow_move, move)
            wrong_hold |= is_grow & regrasp
        done_grasp = is_grasp & held_matches
        stop = wrong_hold | done_grasp | (is_grow & carrying & arrived) | ~(is_go | is_grasp | is_grow)
        if self.noise > 0:
            rng = rng if rng is not None else np.random.default_rng()
            move = np.clip(move + rng.normal(0.0, self.noise, size=move.shape), -1.0, 1.0)
        move[stop] = 0.0

        # Close when the next position touches the object to grasp and no lower slot (which would win) does.
        nxt = np.clip(agent_pos + MOVE_SCALE * move, -ARENA_HALF_WIDTH, ARENA_HALF_WIDTH)
        touch = in_contact(np.linalg.norm(obj_pos - nxt[:, None, :], axis=2), obj_size, AGENT_SIZE, margin)
        lower_free = ~(touch & (slots < reach_slot[:, None])).any(axis=1)
        reaching = (is_grasp | (is_grow & ~carrying)) & ~holding
        if solid:
            # grow: close only where the supply is grasped from behind (the approach decides)
            reach_close = np.where(is_grow, grow_close & touch[rows, supply], touch[rows, reach_slot] & lower_free)
        else:
            reach_close = touch[rows, reach_slot] & lower_free
        close = (reaching & reach_close) | done_grasp | (is_grow & carrying & ~wrong_hold)
        return np.concatenate([move, np.where(close, 1.0, -1.0)[:, None]], axis=1)

    @staticmethod
    def _solid_grow(
        agent_pos: np.ndarray, obj_pos: np.ndarray, obj_size: np.ndarray, supply: np.ndarray, target: np.ndarray,
        carrying: np.ndarray, margin: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Physics Grow: (move (N, 2) in action units, may-close (N,), re-grasp (N,)) for every arena."""
        n, k = obj_size.shape
        rows, slots = np.arange(n), np.arange(k)
        r_a = AGENT_SIZE / 2
        radius = obj_size / 2
        s, t = obj_pos[rows, supply], obj_pos[rows, target]
        r_s, r_t = radius[rows, supply], radius[rows, target]
        w = _unit(t - s)  # direction supply -> target

        # Not carrying: go round to the staging point behind the supply, then straight in to grasp it. The staging
        # direction is the first of STAGE_ANGLES_DEG whose point lies inside the arena and clear of other objects.
        agent_bound = ARENA_HALF_WIDTH - r_a - WALL_MARGIN
        angles = np.radians(np.array(STAGE_ANGLES_DEG))
        dirs = _rotate(-w[:, None, :], angles[None, :])  # (N, A, 2)
        stages = s[:, None, :] + dirs * (r_s + r_a + STAGE_GAP)[:, None, None]
        fits = (np.abs(stages) <= agent_bound).all(axis=2)
        clear = _norm(stages[:, :, None, :] - obj_pos[:, None, :, :]) > (radius + r_a + CLEARANCE)[:, None, :]
        clear[rows, :, supply] = True
        choice = np.argmax(fits & clear.all(axis=2), axis=1)  # 0 (straight behind) when none fits
        stage = np.clip(stages[rows, choice], -agent_bound, agent_bound)
        stage_rel = stage - s
        stage_dist = _norm(stage_rel)
        stage_dir = _unit(stage_rel)
        grasp_point = np.clip(s + stage_dir * (r_s + r_a + TOUCH_GAP)[:, None], -agent_bound, agent_bound)
        rel = agent_pos - s
        cos_cone = np.einsum("nc,nc->n", _unit(rel), stage_dir)
        in_cone = (cos_cone > math.cos(math.radians(CONE_DEG))) & (_norm(rel) < stage_dist + 0.05)
        radii = radius + r_a + CLEARANCE
        radii[rows, supply] = np.minimum(radii[rows, supply], stage_dist - 0.01)
        approach = route(agent_pos, stage, obj_pos, radii, np.ones((n, k), dtype=bool), agent_bound,
                         radius + r_a + TOUCH_GAP)
        reach = np.where(in_cone[:, None], _limit(grasp_point - agent_pos, MOVE_SCALE), approach)

        # Carrying: the supply leads; steer it round the other objects to just touch the target.
        held_dir = _unit(s - agent_pos)
        regrasp = carrying & (np.einsum("nc,nc->n", held_dir, w) < math.cos(math.radians(REGRASP_DEG)))
        contact_point = t - w * (r_s + r_t + TOUCH_GAP)[:, None]
        others = (slots != supply[:, None]) & (slots != target[:, None])
        carry = route(s, contact_point, obj_pos, radius + r_s[:, None] + CLEARANCE, others,
                      ARENA_HALF_WIDTH - r_s, radius + r_s[:, None] + TOUCH_GAP)

        move = np.where(carrying[:, None], carry, reach) / MOVE_SCALE
        return np.clip(move, -1.0, 1.0), in_cone & ~carrying, regrasp
