"""Lossless compact storage of episode observations for checkpoints: keep only what cannot be rebuilt bit for bit.

A replay episode holds T + 1 states ``s_t = [o_t, o_t − o_0]`` (240 float32). Two redundancies are dropped, each
only where a bitwise check on the data says the rebuild is exact, so every float32 array round-trips exactly
(NaN payloads and signed zeros included):

- the difference half: an episode whose second half equals ``o_t − o_0`` computed in float32 (as the env computes
  it) keeps only ``o_t``; any other episode keeps its second half verbatim;
- constant columns: a column of ``o_t`` that no stored episode changes over time (type one-hots, colours) is kept
  once per episode instead of once per step.

On the ``paper`` replay this leaves 15 of 240 values per step (see ``scripts/bench_checkpoint.py``). Encoding and
decoding walk the episodes in chunks, so their temporary memory stays small next to the ring's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

CHUNK_EPISODES = 1024


def _bits(values: np.ndarray) -> np.ndarray:
    """The float32 values as raw uint32 bit patterns (exact comparison, NaN == NaN)."""
    return values.view(np.uint32)


def _chunks(n: int, size: int = CHUNK_EPISODES) -> list[slice]:
    return [slice(start, min(n, start + size)) for start in range(0, n, size)]


def encode(obs: np.ndarray, rows: np.ndarray) -> dict[str, Any]:
    """Pack episodes ``obs[rows]`` of a (E, T+1, D) float32 array (D even) into a dict of compact numpy arrays."""
    if obs.dtype != np.float32 or obs.ndim != 3 or obs.shape[2] % 2:
        raise ValueError(f"expected float32 episodes (E, T+1, D) with D even, got {obs.dtype} {obs.shape}")
    rows = np.asarray(rows, dtype=np.int64)
    n, steps, half = len(rows), obs.shape[1], obs.shape[2] // 2
    derived = np.ones(n, dtype=bool)
    changing = np.zeros(half, dtype=bool)
    for part in _chunks(n):
        block = obs[rows[part]]
        frames = block[:, :, :half]
        rebuilt = frames - frames[:, :1]
        derived[part] = (_bits(rebuilt) == _bits(block[:, :, half:])).all(axis=(1, 2))
        changing |= (_bits(frames) != _bits(frames[:, :1])).any(axis=(0, 1))
    dynamic, static = np.flatnonzero(changing), np.flatnonzero(~changing)
    per_step = np.empty((n, steps, dynamic.size), dtype=np.float32)
    per_episode = np.empty((n, static.size), dtype=np.float32)
    for part in _chunks(n):
        block = obs[rows[part]]
        per_step[part] = block[:, :, dynamic]
        per_episode[part] = block[:, 0, static]
    verbatim = np.flatnonzero(~derived)
    return {
        "steps": steps,
        "dim": obs.shape[2],
        "dynamic_columns": dynamic,
        "static_columns": static,
        "per_step": per_step,
        "per_episode": per_episode,
        "verbatim": verbatim,
        "verbatim_half": obs[rows[verbatim], :, half:],
    }


def decode(packed: dict[str, Any], out: np.ndarray, rows: np.ndarray) -> None:
    """Inverse of :func:`encode`: write the packed episodes into ``out[rows]`` (arrays may be numpy or CPU tensors)."""
    steps, dim = int(packed["steps"]), int(packed["dim"])
    if out.shape[1:] != (steps, dim):
        raise ValueError(f"packed episodes are ({steps}, {dim}), the target holds {out.shape[1:]}")
    rows = np.asarray(rows, dtype=np.int64)
    half = dim // 2
    dynamic, static = np.asarray(packed["dynamic_columns"]), np.asarray(packed["static_columns"])
    per_step, per_episode = np.asarray(packed["per_step"]), np.asarray(packed["per_episode"])
    for part in _chunks(len(rows)):
        block = np.empty((len(rows[part]), steps, dim), dtype=np.float32)
        frames = block[:, :, :half]
        frames[:, :, dynamic] = per_step[part]
        frames[:, :, static] = per_episode[part][:, None, :]
        np.subtract(frames, frames[:, :1], out=block[:, :, half:])
        out[rows[part]] = block
    verbatim = np.asarray(packed["verbatim"])
    out[rows[verbatim], :, half:] = np.asarray(packed["verbatim_half"])


def packed_nbytes(packed: dict[str, Any]) -> int:
    """Bytes held by the packed arrays (what a checkpoint stores for them)."""
    return sum(int(np.asarray(v).nbytes) for v in packed.values() if not isinstance(v, int))
