"""A scripted expert: closed-loop on positions, batched over arenas, for every achievable goal.

It reads only the ``Backend`` protocol arrays (agent, gripper, objects, held, object contacts), the objects' kinds
and the arenas' encoded goals, so it drives the kinematic and the physics backends alike:

- **Go**: drive to a point inside the zone (gripper open).
- **Grasp**: reach the nearest matching object with the gripper open; close when the next position touches it and
  no lower slot (which would win the grasp); keep it closed.
- **Grow**: pick the (target, supply) pair that grows (water for plants; food or water for animals) with the
  shortest trip, grasp the supply as above, steer the *supply* (not the agent: in physics it is held off-centre)
  onto the target until they touch, then stop there (in physics the target gets pushed: contact, not the centre,
  is the aim). Anything else held is released first.

Arenas without an achievable goal get a zero move with the gripper open.
"""

from __future__ import annotations

import itertools

import numpy as np

from grammar.descriptions import zones_of
from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.envs.backend import AGENT_SIZE, ARENA_HALF_WIDTH, MOVE_SCALE
from imagine_phys.envs.kinds import GROWS_WITH
from imagine_phys.envs.playground import Playground

#: Coordinates of the candidate points a Go target is chosen from (the one nearest the origin inside the zone).
ZONE_POINT_GRID = (-0.7, 0.0, 0.7)


def zone_points(vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> np.ndarray:
    """(Z, 2): for each zone of ``vocabulary.zones`` a point well inside it (found with ``zones_of``)."""
    grid = sorted(itertools.product(ZONE_POINT_GRID, repeat=2), key=lambda p: (abs(p[0]) + abs(p[1]), p))
    return np.array([next(p for p in grid if zone in zones_of(*p)) for zone in vocabulary.zones])


class ScriptedExpert:
    """Batched scripted controller: ``act(playground)`` returns actions (N, 3) for every arena's active goal."""

    def __init__(
        self, vocabulary: Vocabulary = DEFAULT_VOCABULARY, noise: float = 0.0, contact_margin: float = 0.0
    ) -> None:
        """``noise``: standard deviation of Gaussian noise added to the move (exploration for datasets);
        ``contact_margin``: extra distance at which the gripper closes (a physics agent cannot overlap objects)."""
        self.vocabulary, self.noise, self.contact_margin = vocabulary, noise, contact_margin
        self.zone_points = zone_points(vocabulary)
        predicates = vocabulary.predicates
        self._go, self._grasp, self._grow = (predicates.index(p) for p in ("Go", "Grasp", "Grow"))

    def act(self, playground: Playground, rng: np.random.Generator | None = None) -> np.ndarray:
        """Actions (N, 3) for the playground's current state and goals."""
        b, goals = playground.backend, playground.goals
        return self.actions(
            b.agent_pos, b.obj_pos, b.obj_size, b.held, playground.scene.kind, goals.predicate, goals.match,
            goals.zone, b.object_contacts(), rng,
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
    ) -> np.ndarray:
        """Actions (N, 3) from state arrays (backend layout) and encoded goals (``goal_check.ActiveGoals``)."""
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
        # a carried supply is steered onto the target (in physics it is held off the agent's centre)
        carry_offset = np.where((is_grow & carrying)[:, None], obj_pos[rows, supply] - agent_pos, 0.0)
        goal_point = np.where(
            is_go[:, None], self.zone_points[np.maximum(zone, 0)], obj_pos[rows, reach_slot] - carry_offset
        )
        move = np.clip((goal_point - agent_pos) / MOVE_SCALE, -1.0, 1.0)
        wrong_hold = holding & ((is_grasp & ~held_matches) | (is_grow & ~carrying))
        done_grasp = is_grasp & held_matches
        stop = wrong_hold | done_grasp | (is_grow & carrying & arrived) | ~(is_go | is_grasp | is_grow)
        if self.noise > 0:
            rng = rng if rng is not None else np.random.default_rng()
            move = np.clip(move + rng.normal(0.0, self.noise, size=move.shape), -1.0, 1.0)
        move[stop] = 0.0

        # Close when the next position touches the object to grasp and no lower slot (which would win) does.
        nxt = np.clip(agent_pos + MOVE_SCALE * move, -ARENA_HALF_WIDTH, ARENA_HALF_WIDTH)
        touch = np.linalg.norm(obj_pos - nxt[:, None, :], axis=2) < (obj_size + AGENT_SIZE) / 2 + self.contact_margin
        lower_free = ~(touch & (slots < reach_slot[:, None])).any(axis=1)
        reaching = (is_grasp | (is_grow & ~carrying)) & ~holding
        close = (reaching & touch[rows, reach_slot] & lower_free) | done_grasp | (is_grow & carrying)
        return np.concatenate([move, np.where(close, 1.0, -1.0)[:, None]], axis=1)
