"""Optional visualisation layer: Rerun recordings of episodes and training, and commands to open them.

Core modules never import this package; it imports them (the envs, the grammar) and rerun-sdk. Names are loaded
on first use, so importing a light submodule (``viewer``, ``recording``) does not import rerun or gymnasium.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "DrawFrame": "debug_draw",
    "RerunDebugDraw": "debug_draw",
    "shapes_in_region": "debug_draw",
    "EpisodeMeta": "episode",
    "EpisodeTrace": "episode",
    "EpisodeRecorder": "recorder",
    "RecordEpisodes": "wrappers",
    "TrainingRecorder": "training",
    "reward_model_scorer": "learned",
    "epoch_callback": "trainer_hooks",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
