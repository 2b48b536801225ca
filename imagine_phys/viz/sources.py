"""An episode as arrays (:class:`EpisodeTrace`), built from observations or backend arrays, and the per-episode
constants (:class:`~imagine_phys.viz.recorder.EpisodeMeta`) read from a Playground's scene.

Decoding observations is what makes recording cheap: a wrapper keeps the (fresh) observation of every step, gathers
the 15 columns a recording needs at the episode's end (:func:`compact_states`), and the recorder decodes all
buffered episodes at once when it sends them.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from imagine_phys.envs.observation import NUM_TYPES, object_offset
from imagine_phys.viz.episode import EpisodeMeta, EpisodeTrace, StateTrace


@cache
def state_columns(num_objects: int = 3, num_types: int = NUM_TYPES) -> np.ndarray:
    """Indices in an observation of the compact state row ``[x, y, gripper, (obj x, obj y, size, held) × K]``."""
    columns = [0, 1, 2]
    for slot in range(num_objects):
        base = object_offset(slot, num_types)
        columns += [base + num_types, base + num_types + 1, base + num_types + 2, base + num_types + 6]
    index = np.array(columns, dtype=np.intp)
    index.setflags(write=False)
    return index


def compact_states(observations: np.ndarray, num_objects: int = 3, num_types: int = NUM_TYPES) -> np.ndarray:
    """(R, 240) observations → (R, 3 + 4K) float32 state rows (one gather)."""
    return np.asarray(observations, dtype=np.float32)[:, state_columns(num_objects, num_types)]


def trace_from_states(states: np.ndarray, rewards: np.ndarray | None = None) -> EpisodeTrace:
    """Decode compact state rows (R, 3 + 4K) into a trace."""
    states = np.asarray(states, dtype=np.float32)
    k = (states.shape[1] - 3) // 4
    objects = states[:, 3:].reshape(len(states), k, 4)
    held_flags = objects[:, :, 3] > 0
    held = np.where(held_flags.any(axis=1), held_flags.argmax(axis=1), -1)
    return EpisodeTrace(
        agent_pos=np.ascontiguousarray(states[:, :2]), gripper_closed=states[:, 2] > 0,
        obj_pos=np.ascontiguousarray(objects[:, :, :2]), obj_size=np.ascontiguousarray(objects[:, :, 2]), held=held,
        rewards=None if rewards is None else np.asarray(rewards, np.float64),
    )


def decode_all(traces: list[EpisodeTrace | StateTrace]) -> list[EpisodeTrace]:
    """Every trace as an :class:`EpisodeTrace`; state traces decoded in one pass."""
    out: list[EpisodeTrace | StateTrace] = list(traces)
    ids = [i for i, t in enumerate(traces) if isinstance(t, StateTrace)]
    if ids:
        group = [t for t in traces if isinstance(t, StateTrace)]  # the traces at ``ids``
        whole = trace_from_states(np.concatenate([t.states for t in group]))
        start = 0
        for i, t in zip(ids, group, strict=True):
            rows = slice(start, start + len(t))
            start += len(t)
            out[i] = EpisodeTrace(
                agent_pos=whole.agent_pos[rows], gripper_closed=whole.gripper_closed[rows],
                obj_pos=whole.obj_pos[rows], obj_size=whole.obj_size[rows], held=whole.held[rows],
                rewards=t.rewards, contacts=t.contacts, object_rewards=t.object_rewards, or_output=t.or_output,
                physics=t.physics,
            )
    return out  # type: ignore[return-value]


def meta_from_playground(
    playground: Any, arena: int = 0, *, goal: str | None = None, times: dict[str, int] | None = None
) -> EpisodeMeta:
    """Goal, object types, colors and RGB of an arena of an ``imagine_phys.envs.playground.Playground``."""
    scene, vocab = playground.scene, playground.vocabulary
    names, palette = vocab.types_sorted, vocab.colors
    types = tuple([names[t] for t in scene.type_id[arena].tolist()])  # tolist: Python ints, no numpy scalars
    colors = tuple([palette[c] for c in scene.color_id[arena].tolist()])
    if goal is None:
        goal = playground.goal(arena)
    return EpisodeMeta(
        goal=goal if goal is not None else "(no goal)", types=types, colors=colors,
        rgb=np.array(scene.rgb[arena], dtype=np.float64), step_duration=playground.backend.step_duration,
        times=dict(times or {}),
    )
