"""The data of one recorded episode: constants (:class:`EpisodeMeta`) and per-step arrays (:class:`EpisodeTrace`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from imagine_phys.viz.space_trace import PhysicsRows


@dataclass(frozen=True)
class EpisodeMeta:
    """What stays fixed during one episode."""

    goal: str
    types: tuple[str, ...]
    colors: tuple[str, ...]
    rgb: np.ndarray  # (K, 3) floats in [0, 1]
    step_duration: float = 0.1  # simulated seconds per env step
    times: Mapping[str, int] = field(default_factory=dict)  # values of extra timelines (e.g. {"epoch": 3})
    labels: tuple[str, ...] = field(init=False, repr=False)  # object labels such as ``red cat``

    def __post_init__(self) -> None:
        object.__setattr__(self, "labels", tuple([f"{c} {t}" for c, t in zip(self.colors, self.types, strict=True)]))


@dataclass
class EpisodeTrace:
    """States of (part of) an episode, one row per state: the reset state, then one per env step."""

    agent_pos: np.ndarray  # (R, 2)
    gripper_closed: np.ndarray  # (R,) bool
    obj_pos: np.ndarray  # (R, K, 2)
    obj_size: np.ndarray  # (R, K) diameters
    held: np.ndarray  # (R,) int slot of the held object, -1 for none
    rewards: np.ndarray | None = None  # (R,) reward of the step that led to each row; NaN rows are skipped
    contacts: np.ndarray | None = None  # (R, K, K) bool object contacts
    object_rewards: np.ndarray | None = None  # (R, K) learned r_i; rows with NaN are skipped
    or_output: np.ndarray | None = None  # (R,) learned OR output; NaN rows are skipped
    physics: PhysicsRows | None = None  # what the Space held at each row (debug-draw layer)

    def __len__(self) -> int:
        return len(self.agent_pos)

    @property
    def num_objects(self) -> int:
        return int(self.obj_pos.shape[1])


@dataclass
class StateTrace:
    """An episode as compact state rows: per row ``[x, y, gripper ±1, (obj x, obj y, size, held ±1) × K]``, the
    columns of the observation a recording needs (see :func:`imagine_phys.viz.sources.compact_states`). Decoded
    into an :class:`EpisodeTrace` only when sent, all buffered episodes in one numpy pass. Optional fields as in
    :class:`EpisodeTrace`."""

    states: np.ndarray  # (R, 3 + 4K) float32
    rewards: np.ndarray | None = None
    contacts: np.ndarray | None = None
    object_rewards: np.ndarray | None = None
    or_output: np.ndarray | None = None
    physics: PhysicsRows | None = None

    def __len__(self) -> int:
        return len(self.states)

    @property
    def num_objects(self) -> int:
        return (self.states.shape[1] - 3) // 4
