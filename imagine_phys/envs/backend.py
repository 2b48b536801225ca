"""The contract between the gymnasium layer and a dynamics backend (kinematic or physics).

A backend simulates N independent arenas at once. The env layer (scene sampling, observation, social partner,
rewards, autoreset) is shared and only talks to this interface, so a policy trained on one backend runs unchanged
on the other. All arrays are float64 numpy arrays owned by the backend and updated in place by ``step``/``reset``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Backend(Protocol):
    """N arenas of K objects each. Rows of every array are arenas; object columns follow scene slot order."""

    num_arenas: int
    num_objects: int
    agent_pos: np.ndarray  # (N, 2) agent centre
    gripper_closed: np.ndarray  # (N,) bool
    obj_pos: np.ndarray  # (N, K, 2) object centres
    obj_size: np.ndarray  # (N, K) diameters
    held: np.ndarray  # (N,) int64: slot of the held object, -1 when nothing is held

    def reset_arenas(self, ids: np.ndarray, obj_pos: np.ndarray, obj_size: np.ndarray, obj_kind: np.ndarray) -> None:
        """Start arenas ``ids`` (M,) with objects (M, K, 2) / (M, K) / kinds (M, K) (``Kind`` codes);
        agent at (0, 0), gripper open, nothing held."""
        ...

    def step(self, actions: np.ndarray) -> None:
        """Advance every arena one env step with actions (N, 3), already checked finite and clipped to [-1, 1]."""
        ...

    def object_contacts(self) -> np.ndarray:
        """(N, K, K) bool, symmetric, False on the diagonal: which objects touch each other now."""
        ...
