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


def _chunks(rows: np.ndarray, size: int = CHUNK_EPISODES) -> list[tuple[slice, slice | np.ndarray]]:
    """(positions in ``rows``, index into the ring) per chunk; the index is a slice (a view, no copy) where the
    chunk's rows are consecutive, as the replay's stored slots always are."""
    chunks: list[tuple[slice, slice | np.ndarray]] = []
    for start in range(0, len(rows), size):
        part = slice(start, min(len(rows), start + size))
        index = rows[part]
        consecutive = index[-1] - index[0] + 1 == index.size and bool(np.all(np.diff(index) == 1))
        chunks.append((part, slice(int(index[0]), int(index[-1]) + 1) if consecutive else index))
    return chunks


def encode(obs: np.ndarray, rows: np.ndarray) -> dict[str, Any]:
    """Pack episodes ``obs[rows]`` of a (E, T+1, D) float32 array (D even) into a dict of compact numpy arrays."""
    if obs.dtype != np.float32 or obs.ndim != 3 or obs.shape[2] % 2:
        raise ValueError(f"expected float32 episodes (E, T+1, D) with D even, got {obs.dtype} {obs.shape}")
    rows = np.asarray(rows, dtype=np.int64)
    n, steps, half = len(rows), obs.shape[1], obs.shape[2] // 2
    chunks = _chunks(rows)
    derived = np.ones(n, dtype=bool)
    changing = np.zeros(half, dtype=bool)
    rebuilt = np.empty((CHUNK_EPISODES, steps, half), dtype=np.float32)
    differs = np.empty((CHUNK_EPISODES, steps, half), dtype=bool)
    for part, index in chunks:
        block = obs[index]
        k = block.shape[0]
        frames, first = block[:, :, :half], block[:, :1, :half]
        np.subtract(frames, first, out=rebuilt[:k])
        np.not_equal(_bits(rebuilt[:k]), _bits(block[:, :, half:]), out=differs[:k])
        derived[part] = ~differs[:k].any(axis=(1, 2))
        np.not_equal(_bits(frames), _bits(first), out=differs[:k])
        changing |= differs[:k].any(axis=(0, 1))
    dynamic, static = np.flatnonzero(changing), np.flatnonzero(~changing)
    per_step = np.empty((n, steps, dynamic.size), dtype=np.float32)
    per_episode = np.empty((n, static.size), dtype=np.float32)
    for part, index in chunks:
        block = obs[index]
        np.take(block, dynamic, axis=2, out=per_step[part])
        np.take(block[:, 0], static, axis=1, out=per_episode[part])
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
    """Inverse of :func:`encode`: write the packed episodes into ``out[rows]``."""
    steps, dim = int(packed["steps"]), int(packed["dim"])
    if out.shape[1:] != (steps, dim):
        raise ValueError(f"packed episodes are ({steps}, {dim}), the target holds {out.shape[1:]}")
    rows = np.asarray(rows, dtype=np.int64)
    half = dim // 2
    dynamic, static = np.asarray(packed["dynamic_columns"]), np.asarray(packed["static_columns"])
    per_step, per_episode = np.asarray(packed["per_step"]), np.asarray(packed["per_episode"])
    first = np.empty((CHUNK_EPISODES, half), dtype=np.float32)
    frames = np.empty((CHUNK_EPISODES, steps, half), dtype=np.float32)
    for part, index in _chunks(rows):
        k = part.stop - part.start
        first[:k, static] = per_episode[part]
        frames[:k] = first[:k, None, :]  # constant columns everywhere (a broadcast copy), then the moving ones
        frames[:k, :, dynamic] = per_step[part]
        if isinstance(index, slice):
            target = out[index]
            target[:, :, :half] = frames[:k]
            np.subtract(frames[:k], frames[:k, :1], out=target[:, :, half:])
        else:
            block = np.empty((k, steps, dim), dtype=np.float32)
            block[:, :, :half] = frames[:k]
            np.subtract(frames[:k], frames[:k, :1], out=block[:, :, half:])
            out[index] = block
    verbatim = np.asarray(packed["verbatim"])
    out[rows[verbatim], :, half:] = np.asarray(packed["verbatim_half"])
