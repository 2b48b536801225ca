"""The contract between the gymnasium layer and a dynamics backend (kinematic or physics).

A backend simulates N independent arenas at once. The env layer (scene sampling, observation, social partner,
rewards, autoreset) is shared and only talks to this interface, so a policy trained on one backend runs unchanged
on the other. All arrays are float64 numpy arrays owned by the backend and updated in place by ``step``/``reset``.

The protocol also carries what callers need to know about a backend (its name, its contact margin, whether bodies
are solid, its step duration and arena size), so nothing probes a backend's config; and the contact rule is written
once, here.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


def in_contact(distance: np.ndarray, size_a: np.ndarray | float, size_b: np.ndarray | float,
               margin: float = 0.0) -> np.ndarray:
    """The contact rule (docs/playground.md, Contact): discs of diameters ``size_a`` and ``size_b`` whose centres are
    ``distance`` apart touch when the distance is strictly below the mean diameter plus ``margin``; elementwise."""
    return np.asarray(distance < (size_a + size_b) * 0.5 + margin)


def contact_matrix(obj_pos: np.ndarray, obj_size: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(..., K, K) bool, symmetric, False on the diagonal: which objects of positions (..., K, 2) and diameters
    (..., K) touch by :func:`in_contact`."""
    pos = np.asarray(obj_pos, dtype=np.float64)
    size = np.asarray(obj_size, dtype=np.float64)
    dx = pos[..., :, None, 0] - pos[..., None, :, 0]
    dy = pos[..., :, None, 1] - pos[..., None, :, 1]
    touching = in_contact(np.sqrt(dx * dx + dy * dy), size[..., :, None], size[..., None, :], margin)
    diagonal = np.arange(size.shape[-1])
    touching[..., diagonal, diagonal] = False
    return touching


class Backend(Protocol):
    """N arenas of K objects each. Rows of every array are arenas; object columns follow scene slot order."""

    # What callers need to know about a backend, read-only (class attributes or properties in an implementation).
    @property
    def name(self) -> str:
        """Registry name: ``"kinematic"`` or ``"physics"``."""
        ...

    @property
    def contact_margin(self) -> float:
        """Extra distance of the contact rule (:func:`in_contact`): 0.0 for the kinematic rule."""
        ...

    @property
    def solid(self) -> bool:
        """Bodies block each other and a held object keeps the offset at which it was grasped (the physics backend);
        False: bodies pass through each other and a held object sits on the agent's centre (the kinematic one)."""
        ...

    @property
    def step_duration(self) -> float:
        """Simulated seconds per env step (nominal for the kinematic backend, which has no time)."""
        ...

    @property
    def arena_half_width(self) -> float:
        """Half-width of the square the agent and objects stay in (``scene.arena.ARENA_HALF_WIDTH`` by default)."""
        ...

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
