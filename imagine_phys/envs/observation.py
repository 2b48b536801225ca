"""The observation both backends share (docs/observation.md, Layout), built for N arenas into one preallocated float32
buffer.

``o_t`` (120) = body (x, y, gripper ±1) + K × object (39): [0:32] type one-hot in alphabetical type order,
[32:34] x, y, [34] size, [35:38] R, G, B, [38] held ±1. The observation is ``s_t = [o_t, o_t − o_0]`` (240).
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from grammar.vocabulary import DEFAULT_VOCABULARY

BODY_SIZE = 3
GRIPPER_INDEX = 2  # the body block: agent x, y, gripper (±1)
NUM_TYPES = len(DEFAULT_VOCABULARY.types_sorted)
#: Offsets inside one object's block.
TYPE_SLICE = slice(0, NUM_TYPES)
POS_SLICE = slice(NUM_TYPES, NUM_TYPES + 2)
SIZE_INDEX = NUM_TYPES + 2
RGB_SLICE = slice(NUM_TYPES + 3, NUM_TYPES + 6)
HELD_INDEX = NUM_TYPES + 6
OBJECT_SIZE = NUM_TYPES + 7  # 39
#: Every observation value lies in [-OBS_BOUND, OBS_BOUND]: positions within ±1.2 (so deltas within ±2.4), sizes
#: at most 1 (scene validation, growth cap 0.34), RGB in [0, 1], one-hot and ±1 flags.
OBS_BOUND = 2.5


def frame_size(num_objects: int = 3, num_types: int = NUM_TYPES) -> int:
    """Length of ``o_t``: 120 for 3 objects and 32 types."""
    return BODY_SIZE + num_objects * (num_types + 7)


def object_offset(slot: int, num_types: int = NUM_TYPES) -> int:
    """Index of object ``slot``'s block in ``o_t``."""
    return BODY_SIZE + (num_types + 7) * slot


@cache
def substate_columns(num_objects: int = 3, num_types: int = NUM_TYPES) -> np.ndarray:
    """Read-only (K, 2·(3 + 39)) columns of ``s_t`` making [body, Δbody, obj_i, Δobj_i]: the one sub-state index."""
    half = frame_size(num_objects, num_types)
    body = np.broadcast_to(np.arange(BODY_SIZE, dtype=np.int64), (num_objects, BODY_SIZE))
    offsets = np.array([object_offset(slot, num_types) for slot in range(num_objects)], dtype=np.int64)
    obj = offsets[:, None] + np.arange(num_types + 7, dtype=np.int64)
    columns = np.concatenate([body, body + half, obj, obj + half], axis=1)
    columns.setflags(write=False)
    return columns


def object_substates(obs: np.ndarray, num_objects: int = 3, num_types: int = NUM_TYPES) -> np.ndarray:
    """Per-object inputs of modular networks (..., K, 2·(3 + 39)): [body, Δbody, obj_i, Δobj_i] (84 by default)."""
    width = 2 * frame_size(num_objects, num_types)
    if obs.shape[-1] != width:
        raise ValueError(f"expected states of width {width}, got {obs.shape[-1]}")
    return np.take(obs, substate_columns(num_objects, num_types), axis=-1)  # obs[..., columns], but C-ordered


class ObservationBuilder:
    """``s_t`` for N arenas: ``o_t`` is kept in one contiguous (N, 120) frame whose static fields (one-hot, RGB) are
    written at reset and dynamic ones every step; ``observation()`` assembles a fresh (N, 240) ``[o_t, o_t - o_0]``."""

    def __init__(self, num_arenas: int, num_objects: int = 3, num_types: int = NUM_TYPES) -> None:
        self.num_arenas, self.num_objects, self.num_types = num_arenas, num_objects, num_types
        self.size = frame_size(num_objects, num_types)
        self.frame = np.zeros((num_arenas, self.size), dtype=np.float32)  # o_t
        self.initial = np.zeros((num_arenas, self.size), dtype=np.float32)  # o_0
        # flat index of slot 0's held flag in each row; held = -1 lands on the row's gripper field (overwritten next)
        self._held_base = np.arange(num_arenas) * self.size + BODY_SIZE + HELD_INDEX
        self._slots = np.arange(num_objects)
        if BODY_SIZE + HELD_INDEX - OBJECT_SIZE != 2:
            raise AssertionError("held = -1 must land on the gripper field")
        self._bind_views()

    def _bind_views(self) -> None:
        """Views of the frame (rebuilt after unpickling); made once, as a view costs as much as the write it serves."""
        n, k, t = self.num_arenas, self.num_objects, self.num_types
        self.objects = self.frame[:, BODY_SIZE:].reshape(n, k, t + 7)
        if not np.shares_memory(self.objects, self.frame):
            raise AssertionError("object blocks must be views of the frame")
        self._flat = self.frame.reshape(-1)
        self._agent_xy, self._gripper = self.frame[:, :2], self.frame[:, 2]
        self._obj_xy = self.objects[:, :, t : t + 2]
        self._size = self.objects[:, :, t + 2]
        self._held = self.objects[:, :, t + 6]

    def __getstate__(self) -> dict[str, Any]:
        keep = ("num_arenas", "num_objects", "num_types", "size", "frame", "initial", "_held_base", "_slots")
        return {key: self.__dict__[key] for key in keep}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()

    def reset_arenas(
        self, ids: np.ndarray, type_id: np.ndarray, rgb: np.ndarray, backend_state: tuple[np.ndarray, ...]
    ) -> None:
        """New episodes in arenas ``ids``: write their static fields, then their first frame, and keep it as o_0."""
        t = self.num_types
        self.objects[ids, :, :t] = 0.0
        self.objects[ids[:, None], self._slots, type_id] = 1.0
        self.objects[ids, :, t + 3 : t + 6] = rgb
        self.update(*backend_state)
        self.initial[ids] = self.frame[ids]

    def update(
        self, agent_pos: np.ndarray, gripper_closed: np.ndarray, obj_pos: np.ndarray, obj_size: np.ndarray,
        held: np.ndarray,
    ) -> None:
        """Write the dynamic fields of every arena's ``o_t`` from backend arrays (``held``: slot or -1)."""
        np.copyto(self._agent_xy, agent_pos, casting="same_kind")
        np.copyto(self._obj_xy, obj_pos, casting="same_kind")
        np.copyto(self._size, obj_size, casting="same_kind")
        self._held.fill(-1.0)
        self._flat.put(self._held_base + OBJECT_SIZE * held, 1.0)
        self._gripper.fill(-1.0)  # after the held flags (see _held_base)
        np.copyto(self._gripper, 1.0, where=gripper_closed)

    def observation(self) -> np.ndarray:
        """A fresh (N, 240) float32 array ``[o_t, o_t - o_0]``."""
        out = np.empty((self.num_arenas, 2 * self.size), dtype=np.float32)
        out[:, : self.size] = self.frame
        np.subtract(self.frame, self.initial, out=out[:, self.size :])
        return out
