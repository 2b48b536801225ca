"""State ablations for reward-transfer experiments: observations with one kind of information removed, so that a
reward trained and tested on ablated states shows how much it relied on it (``scripts/reward_transfer.py``).

- ``positions``: every object's position and position delta set to 0;
- ``held-centre``: held objects moved to the agent's centre (where the kinematic backend keeps them);
- ``gripper``: the gripper state and its delta set to 0;
- ``gripper-scaled``: the gripper (±1) mapped to 0 / 1 and its delta (0 or ±2) to 0 / ±1, the scale of a held flag
  entered once rather than a ±1 level plus a step of 2.
"""

from __future__ import annotations

import numpy as np

from imagine_phys.envs.observation import GRIPPER_INDEX as GRIPPER
from imagine_phys.envs.observation import NUM_TYPES, frame_size, object_offset

#: The ablations by name; ``none`` leaves the states as they are.
ABLATIONS: tuple[str, ...] = ("none", "positions", "held-centre", "gripper", "gripper-scaled")
NUM_OBJECTS = 3
POS, HELD = NUM_TYPES, NUM_TYPES + 6  # inside an object block: position (2), then size, RGB, held flag


def ablate(states: np.ndarray, ablation: str) -> np.ndarray:
    """A copy of ``states`` (R, 240) with the ablation applied (one of :data:`ABLATIONS`)."""
    out = np.array(states, dtype=np.float32, copy=True)
    half = frame_size(NUM_OBJECTS, NUM_TYPES)
    if ablation not in ABLATIONS:
        raise ValueError(f"unknown ablation {ablation!r}; expected one of {', '.join(ABLATIONS)}")
    if ablation == "gripper":
        out[:, [GRIPPER, half + GRIPPER]] = 0.0
    elif ablation == "gripper-scaled":
        out[:, GRIPPER] = (out[:, GRIPPER] + 1.0) / 2.0
        out[:, half + GRIPPER] /= 2.0
    for slot in range(NUM_OBJECTS):
        pos = object_offset(slot, NUM_TYPES) + POS
        if ablation == "positions":
            out[:, [pos, pos + 1, half + pos, half + pos + 1]] = 0.0
        elif ablation == "held-centre":
            held = np.flatnonzero(out[:, object_offset(slot, NUM_TYPES) + HELD] > 0)
            shift = out[held, 0:2] - out[held, pos : pos + 2]
            out[np.ix_(held, np.array([pos, pos + 1], dtype=np.intp))] += shift
            out[np.ix_(held, np.array([half + pos, half + pos + 1], dtype=np.intp))] += shift
    return out
