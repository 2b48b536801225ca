"""The learners' view of the observation (docs/observation.md, Sub-states): state sizes and the torch gathers over
them that the agent and the reward function share.

The state is ``[o_t (120), o_t - o_0 (120)]`` with ``o_t = body (3) + 3 × object (39)`` (``envs.observation``). The
modular networks read per-object sub-states ``[body, Δbody, obj_i, Δobj_i]`` (84), whose columns
``envs.observation.substate_columns`` defines; this module turns a batch of states into sub-states with one
cached-index gather, and permutes object slots (HER and reward-data augmentation).
"""

from __future__ import annotations

from functools import cache
from itertools import permutations

import numpy as np
import torch

from imagine_phys.envs.observation import BODY_SIZE, OBJECT_SIZE, frame_size, object_offset, substate_columns

NUM_OBJECTS = 3
HALF_DIM = frame_size(NUM_OBJECTS)  # 120: o_t
STATE_DIM = 2 * HALF_DIM  # 240: [o_t, o_t - o_0]
SUBSTATE_DIM = 2 * BODY_SIZE + 2 * OBJECT_SIZE  # 84


@cache
def _gather_columns(num_objects: int, appended: int) -> np.ndarray:
    """Read-only flat column list for ``object_substates``: each object's sub-state columns, then the appended ones."""
    extra = 2 * frame_size(num_objects) + np.arange(appended, dtype=np.int64)
    columns = np.concatenate(
        [substate_columns(num_objects), np.broadcast_to(extra, (num_objects, appended))], axis=1
    ).reshape(-1)
    columns.setflags(write=False)
    return columns


def object_substates(states: torch.Tensor, appended: int = 0, num_objects: int = NUM_OBJECTS) -> torch.Tensor:
    """(B, 240 + m) states → (B, K, 84 + m) sub-states ``[body, Δbody, obj_i, Δobj_i]``, each followed by the last m
    columns (``appended``, e.g. the action), in one ``index_select``: the gather shared by the agent and the reward.

    (``index_select`` on a flat column list is ~6× faster on CPU than advanced indexing with a (K, 84) index.)
    """
    if states.shape[1] != 2 * frame_size(num_objects) + appended:
        raise ValueError(f"states of width {states.shape[1]} do not hold {num_objects} objects and {appended} more")
    columns = index_on_device(_gather_columns(num_objects, appended), states.device)
    return states.index_select(1, columns).view(states.shape[0], num_objects, SUBSTATE_DIM + appended)


_DEVICE_COPIES: dict[tuple[int, str], torch.Tensor] = {}


def index_on_device(index: np.ndarray, device: torch.device) -> torch.Tensor:
    """A cached torch copy of a read-only (module-level, never freed) int64 index array on ``device``."""
    key = (id(index), str(device))
    tensor = _DEVICE_COPIES.get(key)
    if tensor is None:
        tensor = _DEVICE_COPIES[key] = torch.from_numpy(index.copy()).to(device)
    return tensor


@cache
def slot_permutation_table(num_objects: int = NUM_OBJECTS) -> tuple[tuple[tuple[int, ...], ...], np.ndarray]:
    """All slot permutations and, for each, the (240,) column index that applies it to a state (both halves)."""
    half = frame_size(num_objects)
    perms = tuple(permutations(range(num_objects)))
    table = np.empty((len(perms), 2 * half), dtype=np.int64)
    for p, perm in enumerate(perms):
        cols = list(range(BODY_SIZE))
        for src in perm:
            cols.extend(range(object_offset(src), object_offset(src) + OBJECT_SIZE))
        cols_arr = np.asarray(cols)
        table[p] = np.concatenate([cols_arr, cols_arr + half])
    table.setflags(write=False)
    return perms, table


def permute_object_slots(states: torch.Tensor, perm_ids: torch.Tensor) -> torch.Tensor:
    """Reorder the object blocks of each state (both halves): row n gets permutation ``perm_ids[n]`` (0..5).

    New slot j holds old slot ``perms[perm_ids[n]][j]`` where ``perms = slot_permutation_table()[0]``.
    """
    table = index_on_device(slot_permutation_table()[1], states.device)
    return torch.gather(states, 1, table[perm_ids])
