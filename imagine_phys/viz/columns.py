"""Sending only what changed: per-row instance lists compared with the previous row, so unchanged rows are skipped.

Rerun resolves a component at a time as its latest value at or before it (latest-at), so a row equal to the one
before it adds nothing to what the viewer shows (a view set to a visible time range draws the rows sent).
Recordings skip such rows: an object that does not move costs no rows, a grasp strip costs rows while it is held
plus one empty row when it is let go. What Rerun costs is per row sent (index columns, offsets and compression: an
empty row costs about as much as a full one), so this is the recorder's main saving. Components that belong
together (an archetype's positions and radii) go on the same rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias

import numpy as np
import pyarrow as pa
import rerun as rr

_STRIPS_TYPE = rr.components.LineStrip2DBatch._ARROW_DATATYPE
_TEXT_TYPE = rr.components.TextBatch._ARROW_DATATYPE


#: The rerun archetype classes whose ``columns(**components)`` the recorders send row by row.
ColumnArchetype: TypeAlias = type[rr.Points2D] | type[rr.LineStrips2D] | type[rr.Ellipses2D]


def changed_rows(flat: np.ndarray, counts: np.ndarray, first: np.ndarray | None = None) -> np.ndarray:
    """(R,) bool: rows whose instances differ from the previous row's, in number or in any value.

    Args:
        flat: (I, ...) the instances of every row, row after row.
        counts: (R,) instances per row (summing to I).
        first: (R,) bool rows to keep whatever they hold (e.g. the first row of a batch); row 0 is always kept.
    """
    counts = np.asarray(counts, dtype=np.int64)
    r = len(counts)
    keep = np.ones(r, dtype=bool)
    if r <= 1:
        return keep
    flat = np.asarray(flat)
    flat = flat.reshape(len(flat), int(np.prod(flat.shape[1:], dtype=np.int64)))
    if counts.min() == counts.max():  # the common case: as many instances on every row
        rows = flat.reshape(r, -1)
        keep[1:] = (rows[1:] != rows[:-1]).any(axis=1) if rows.shape[1] else False
    else:
        same = np.zeros(r, dtype=bool)
        same[1:] = counts[1:] == counts[:-1]
        row_of = np.repeat(np.arange(r), counts)
        elements = np.flatnonzero(same[row_of])  # instances of rows as long as the row before
        differs = (flat[elements] != flat[elements - counts[row_of[elements]]]).any(axis=1)
        differing_rows = np.bincount(row_of[elements[differs]], minlength=r) > 0
        keep = ~same | differing_rows
    keep[0] = True
    if first is not None:
        keep |= np.asarray(first, dtype=bool)
    return keep


def plot_rows(values: np.ndarray, group: np.ndarray) -> np.ndarray:
    """(R,) bool: the samples a line plot needs to look the same, and latest-at to give every row its value: a
    sample is dropped only when it equals both neighbours of its group (a flat run is drawn by its two ends).

    Args:
        values: (R,) or (R, K) samples. group: (R,) group of each row (episode index): runs never span groups.
    """
    v = np.asarray(values)
    n = len(v)
    v = v.reshape(n, int(np.prod(v.shape[1:], dtype=np.int64)))
    same_prev = np.zeros(n, dtype=bool)
    if n > 1:
        same_prev[1:] = (v[1:] == v[:-1]).all(axis=1) & (group[1:] == group[:-1])
    same_next = np.zeros(n, dtype=bool)
    same_next[:-1] = same_prev[1:]
    return ~(same_prev & same_next)


def select_rows(flat: np.ndarray, counts: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The instances and counts of the rows where ``rows`` (R,) bool is True."""
    counts = np.asarray(counts, dtype=np.int64)
    flat = np.asarray(flat)
    if len(counts) and counts.min() == counts.max():  # as many instances on every row: select whole rows
        per_row = flat.reshape(len(counts), -1, *flat.shape[1:])
        return per_row[rows].reshape(-1, *flat.shape[1:]), counts[rows]
    return flat[np.repeat(rows, counts)], counts[rows]


def strips_array(strips: np.ndarray) -> pa.Array:
    """(S, P, 2) strips of P points as Rerun's LineStrip2D arrow array, built from numpy without a per-strip loop
    (rerun-sdk's own conversion walks the strips in Python: ~0.5 µs each)."""
    strips = np.ascontiguousarray(strips, dtype=np.float32)
    s, p = strips.shape[0], (strips.shape[1] if strips.ndim == 3 else 0)
    points = pa.FixedSizeListArray.from_arrays(pa.array(strips.reshape(-1)), type=_STRIPS_TYPE.value_type)
    offsets = pa.array(np.arange(0, s * p + 1, max(p, 1), dtype=np.int32)[: s + 1])
    return pa.ListArray.from_arrays(offsets, points, type=_STRIPS_TYPE)


def text_array(texts: Sequence[str]) -> pa.Array:
    """Strings as Rerun's Text arrow array in one pyarrow call (rerun-sdk converts them one by one: ~8 µs each)."""
    return pa.array(list(texts), type=_TEXT_TYPE)
