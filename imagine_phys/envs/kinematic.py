"""The kinematic backend: the original Playground's dynamics (docs/kinematic_quirks.md, Step order) for N arenas as
numpy array operations."""

from __future__ import annotations

from typing import Any

import numpy as np

from imagine_phys.envs.backend import in_contact
from imagine_phys.scene.arena import AGENT_SIZE, ARENA_HALF_WIDTH, MOVE_SCALE
from imagine_phys.scene.kinds import GROWS_WITH

#: Size added per contacting supply per step, and the size growth stops at: the largest sampled size plus one step,
#: computed as the original does (0.3 + 0.04 is one float ulp below 0.34, so sizes match it bit for bit).
GROWTH_STEP = 0.04
GROWTH_CAP = 0.3 + GROWTH_STEP


class KinematicBackend:
    """N arenas of K objects with the original's kinematic rules, faithful quirks included (docs/kinematic_quirks.md).

    One step, for every arena at once: move the agent ``pos ← clip(pos + 0.15·a[0:2], ±1.2)`` (no collisions: it
    passes through objects); gripper closed iff ``a[2] > 0`` (a level, not a toggle); then, as the original does,
    each object in slot order: its growth, its grasp/release, and, if held, its jump to the agent. "In contact" means
    centre distance < mean of the two sizes (agent size 0.05).

    Quirks of the original, reproduced on purpose:

    - **Growth sees the objects as they are at its slot's turn.** A living object tests each supply where it is at
      that moment: a held supply in a *lower* slot has already followed the hand this step (growth on the step it
      arrives); one in a *higher* slot has not (it is where it ended the previous step: growth one step late). The
      living object tests from its own position at the start of the step (a held living object: one step behind).
    - **Growth**: a living object grows by +0.04 per supply it touches (animals: food or water; plants: water only;
      from ``kinds.GROWS_WITH``), up to 0.34 (an object set larger than the cap never shrinks). Supplies are tested
      in slot order against the size already grown by the earlier ones. Supplies are never consumed; a held living
      object can grow too.
    - **First slot wins the grasp.** If nothing is held and the gripper is closed, the lowest slot touching the
      agent (at its new position, object at its pre-follow position, size after this step's growth) is grasped, so
      walking into an object with the gripper closed grasps it. At most one object is held.
    - **Release can fail on a long move.** Opening releases the held object only if it is still in contact with the
      agent's *new* position; the object sits at the agent's previous position, so a move longer than the contact
      radius ``(size + 0.05) / 2`` keeps it held (it follows the agent again).

    Batched in two passes, which gives the slot-by-slot result exactly: growth of every object with all objects
    where they started the step, then grasp/release and the follow; then the living objects in a slot above the
    held object that grow with it are grown again from their start size, with the held object at the hand. (Before
    the held slot's turn nothing has moved, so the first pass is exact for every slot whose grasp decision counts.)

    Positions are stored as complex numbers (x + iy), contiguous per arena; ``agent_pos`` / ``obj_pos`` are float
    views of them. Growth is tested only on the (living, supply) pairs that can grow, listed at reset.
    """

    name = "kinematic"
    #: The contact rule as it stands: no margin.
    contact_margin = 0.0
    #: Bodies pass through each other; a held object sits on the agent's centre.
    solid = False
    #: Nominal seconds per env step (the kinematic rules have no time; the recorder's clock uses it).
    step_duration = 0.1
    arena_half_width = ARENA_HALF_WIDTH

    def __init__(self, num_arenas: int, num_objects: int = 3) -> None:
        n, k = num_arenas, num_objects
        self.num_arenas, self.num_objects = n, k
        self._agent_z = np.zeros(n, dtype=np.complex128)
        # objects in columns 0..K-1; column K is a spare cell where the flat index row * (K + 1) - 1 of "held = -1"
        # lands (the previous row's spare), so the follow step needs no mask
        self._obj_store = np.zeros((n, k + 1), dtype=np.complex128)
        self.obj_size = np.zeros((n, k))
        self.obj_kind = np.zeros((n, k), dtype=np.int64)
        self.gripper_closed = np.zeros(n, dtype=bool)
        self.held = np.full(n, -1, dtype=np.int64)
        self._grows = np.zeros((n, k, k), dtype=bool)  # [n, i, j]: object i grows when touching object j
        self._growth_limit = np.zeros((n, k))
        self._pair_i = self._pair_j = np.zeros(0, dtype=np.int64)  # flat store indices of the pairs that grow
        self._pair_si = self._pair_sj = np.zeros(0, dtype=np.int64)  # the same pairs as flat size indices
        self._pair_slot_i = self._pair_slot_j = self._pair_arena = np.zeros(0, dtype=np.int64)
        self._ranks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # per supply rank: (pairs, si, sj)
        self._pair_reach = np.zeros(0)
        self._size_start = np.zeros(n * k)  # sizes before this step's growth (valid while _grew_now)
        self._grew_now = False
        self._regrow = np.zeros(n * k, dtype=bool)  # scratch: living objects whose growth is redone
        self._growth_dirty = False  # positions or sizes changed since growth was last found idle
        self._holding = False  # some arena holds an object
        # Contact scratch: columns 0..K-1 agent-object contact, K a True sentinel (argmax = K: no contact), K+1 a
        # False sentinel that flat index ``row * (K + 2) - 1`` (held = -1) lands on.
        self._touch = np.zeros((n, k + 2), dtype=bool)
        self._touch[:, k] = True
        self._touch_rows = np.arange(n) * (k + 2)
        self._obj_rows = np.arange(n) * (k + 1)
        self._last_actions: np.ndarray | None = None
        self._num_objects = np.int64(k)
        self._radius = np.zeros((n, k))  # agent-object contact distance, (size + 0.05) / 2
        self._dist = np.zeros((n, k))
        self._move = np.zeros((n, 2))
        self._distinct = ~np.eye(k, dtype=bool)
        self._bind_views()

    def _bind_views(self) -> None:
        """Views into the state arrays (rebuilt after unpickling, which would copy them apart)."""
        n, k = self.num_arenas, self.num_objects
        self._obj_z = self._obj_store[:, :k]
        self._obj_flat = self._obj_store.reshape(-1)
        self.agent_pos: np.ndarray = self._agent_z.view(np.float64).reshape(n, 2)
        self.obj_pos: np.ndarray = self._obj_store.view(np.float64).reshape(n, k + 1, 2)[:, :k]
        self._size_flat = self.obj_size.reshape(-1)
        self._limit_flat = self._growth_limit.reshape(-1)
        self._touch_obj, self._touch_first = self._touch[:, :k], self._touch[:, : k + 1]
        self._touch_flat = self._touch.reshape(-1)

    def __getstate__(self) -> dict[str, Any]:
        views = ("_obj_z", "_obj_flat", "agent_pos", "obj_pos", "_size_flat", "_limit_flat", "_touch_obj",
                 "_touch_first", "_touch_flat", "_last_actions", "_actions_xy", "_actions_grip")
        return {key: value for key, value in self.__dict__.items() if key not in views}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._last_actions = None
        self._bind_views()

    def reset_arenas(self, ids: np.ndarray, obj_pos: np.ndarray, obj_size: np.ndarray, obj_kind: np.ndarray) -> None:
        """Start arenas ``ids`` with these objects; agent at (0, 0), gripper open, nothing held."""
        self._agent_z[ids] = 0.0
        self.obj_pos[ids] = obj_pos
        self.obj_size[ids] = obj_size
        self.obj_kind[ids] = obj_kind
        self.gripper_closed[ids] = False
        self.held[ids] = -1
        self._grows[ids] = GROWS_WITH[obj_kind[:, :, None], obj_kind[:, None, :]] & self._distinct
        self._growth_limit[ids] = np.maximum(obj_size, GROWTH_CAP)
        arena, i, j = np.nonzero(self._grows)
        k = self.num_objects
        self._pair_i, self._pair_j, self._pair_si = arena * (k + 1) + i, arena * (k + 1) + j, arena * k + i
        self._pair_sj = arena * k + j
        self._pair_arena, self._pair_slot_i, self._pair_slot_j = arena, i, j
        # rank of each pair among its living object's supplies, in slot order (pairs are sorted by arena, i, j)
        index = np.arange(len(i))
        first = np.maximum.accumulate(np.where(np.r_[True, self._pair_si[1:] != self._pair_si[:-1]], index, 0))
        rank = index - first
        self._ranks = [(sel, self._pair_si[sel], self._pair_sj[sel])
                       for sel in (np.flatnonzero(rank == r) for r in range(int(rank.max(initial=-1)) + 1))]
        self._holding = bool(np.count_nonzero(self.held + 1))
        self._growth_dirty = True
        self._sizes_changed()

    def _sizes_changed(self) -> None:
        np.add(self.obj_size, AGENT_SIZE, out=self._radius)
        self._radius *= 0.5
        self._pair_reach = (self._size_flat.take(self._pair_si) + self._size_flat.take(self._pair_sj)) * 0.5

    def step(self, actions: np.ndarray) -> None:
        """Advance every arena one step; ``actions`` (N, 3) are finite and already clipped to [-1, 1]."""
        if actions is not self._last_actions:  # views of the caller's buffer, made once per buffer
            self._last_actions, self._actions_xy, self._actions_grip = actions, actions[:, :2], actions[:, 2]
        agent = self.agent_pos
        np.multiply(self._actions_xy, MOVE_SCALE, out=self._move)
        agent += self._move
        np.minimum(agent, ARENA_HALF_WIDTH, out=agent)
        np.maximum(agent, -ARENA_HALF_WIDTH, out=agent)
        gripper = np.greater(self._actions_grip, 0.0, out=self.gripper_closed)
        self._grew_now = False
        if self._growth_dirty and len(self._pair_i):
            self._growth_dirty = self._grow(None)
        if not (self._holding or np.count_nonzero(gripper)):
            return
        held = self.held
        np.abs(np.subtract(self._obj_z, self._agent_z[:, None]), out=self._dist)
        np.less(self._dist, self._radius, out=self._touch_obj)
        first = self._touch_first.argmax(axis=1)  # lowest touching slot, K if none
        touch_held = self._touch_flat.take(self._touch_rows + held)  # False when nothing is held
        release = touch_held > gripper  # touching the held object with the gripper open
        grasp = gripper > (held >= 0)  # closed and empty-handed ...
        grasp &= first < self._num_objects  # ... and touching something: the first slot wins
        np.copyto(held, -1, where=release)
        np.copyto(held, first, where=grasp)
        self._obj_flat.put(self._obj_rows + held, self._agent_z)  # the held object follows (-1: a spare cell)
        self._holding = bool(np.count_nonzero(held >= 0))
        self._growth_dirty |= self._holding
        if self._holding and len(self._pair_i):
            self._regrow_after_held(held)

    def _regrow_after_held(self, held: np.ndarray) -> None:
        """Redo the growth of living objects in a slot above the held object that grow with it: in slot order they
        came after it, so they see it at the hand (the first pass saw it where it started the step)."""
        h = held.take(self._pair_arena)
        late = self._pair_slot_j == h
        late &= self._pair_slot_i > h
        if not np.count_nonzero(late):
            return
        living = self._pair_si[late]
        if self._grew_now:
            self._size_flat[living] = self._size_start[living]
            self._sizes_changed()
        regrow = self._regrow
        regrow[living] = True
        only = regrow.take(self._pair_si)
        regrow[living] = False
        self._grow(only)

    def _grow(self, only: np.ndarray | None) -> bool:
        """One step of growth on the pairs that can grow (or on those in ``only``), each living object testing its
        supplies in slot order with its size grown so far; returns whether any pair touches."""
        obj, size = self._obj_flat, self._size_flat
        dist = np.abs(obj.take(self._pair_i) - obj.take(self._pair_j))
        touching = dist < self._pair_reach  # with the sizes before growth: none touching, none grows
        if only is not None:
            touching &= only
        if not np.count_nonzero(touching):
            return False
        if only is None:
            np.copyto(self._size_start, size)
            self._grew_now = True
        for rank, (sel, si, sj) in enumerate(self._ranks):
            if rank == 0:
                hit = touching.take(sel)
            else:  # against the size the earlier supplies gave
                hit = dist.take(sel) < (size.take(si) + size.take(sj)) * 0.5
                if only is not None:
                    hit &= only.take(sel)
            grown = si.compress(hit)
            size.put(grown, np.minimum(size.take(grown) + GROWTH_STEP, self._limit_flat.take(grown)))
        self._sizes_changed()
        return True

    def object_contacts(self) -> np.ndarray:
        """(N, K, K) bool, symmetric, False on the diagonal: which objects touch each other now (the contact rule,
        :func:`~imagine_phys.envs.backend.in_contact`, on the complex positions; the step's grasp and growth tests
        apply it with reaches cached per reset)."""
        size = self.obj_size
        distance = np.abs(self._obj_z[:, :, None] - self._obj_z[:, None, :])
        touching = in_contact(distance, size[:, :, None], size[:, None, :])
        diagonal = np.arange(self.num_objects)
        touching[:, diagonal, diagonal] = False
        return touching
