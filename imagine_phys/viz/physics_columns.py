"""Debug-draw primitives of many rows as flat arrays (:class:`FrameColumns`), and sending them to Rerun.

Both ways of drawing a Space end here: Chipmunk's traversal (:class:`~imagine_phys.viz.debug_draw.DrawFrame` per
step, :meth:`FrameColumns.from_frames`) and the per-step trace of body poses
(:mod:`imagine_phys.viz.space_trace`). :func:`send_frame_columns` sends each entity's rows that changed
(:mod:`imagine_phys.viz.columns`), colors on their own rows.

Entities under ``root`` (``world/physics``): ``circles`` (Ellipses2D), ``segments`` (LineStrips2D: segment shapes and
the rotation tick of every circle), ``polygons``, ``joints`` (constraints between two dynamic bodies: the grasp),
``drives`` (constraints to a kinematic or static body: the agent's drive), ``collisions`` (contact ticks), and
``static`` (the walls, logged once).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr

from imagine_phys.viz import palette as pal
from imagine_phys.viz.columns import ColumnArchetype, changed_rows, select_rows, strips_array
from imagine_phys.viz.debug_draw import DrawFrame

#: ``indexes(rows) -> time columns`` of the given rows (ints into the rows of the columns being sent).
Indexes = Callable[[np.ndarray], list[rr.TimeColumn]]


def _counts(n: int) -> np.ndarray:
    return np.zeros(n, dtype=np.int64)


@dataclass
class FrameColumns:
    """The primitives of R rows: flat instance arrays and instances per row (``*_counts``, (R,))."""

    circles: np.ndarray  # (C, 3) float32 x, y, radius
    circle_colors: np.ndarray  # (C, 4) uint8
    circle_counts: np.ndarray
    segments: np.ndarray  # (S, 2, 2) float32
    segment_colors: np.ndarray  # (S, 4) uint8
    segment_counts: np.ndarray
    joints: np.ndarray  # (J, 4, 2) float32: body A → anchor A → anchor B → body B
    joint_counts: np.ndarray
    drives: np.ndarray  # (D, 4, 2) float32
    drive_counts: np.ndarray
    polygons: list[np.ndarray]  # closed (n + 1, 2) strips
    polygon_colors: np.ndarray  # (P, 4) uint8
    polygon_counts: np.ndarray
    collisions: np.ndarray  # (X, 2, 2) float32 contact ticks
    collision_counts: np.ndarray
    style_rows: np.ndarray | None = None  # (R,) bool: rows whose colors may differ from the row before; None: any

    def __len__(self) -> int:
        return len(self.circle_counts)

    @classmethod
    def empty(cls, rows: int) -> FrameColumns:
        """R rows drawing nothing."""
        return cls(
            np.zeros((0, 3), np.float32), np.zeros((0, 4), np.uint8), _counts(rows),
            np.zeros((0, 2, 2), np.float32), np.zeros((0, 4), np.uint8), _counts(rows),
            np.zeros((0, 4, 2), np.float32), _counts(rows), np.zeros((0, 4, 2), np.float32), _counts(rows),
            [], np.zeros((0, 4), np.uint8), _counts(rows), np.zeros((0, 2, 2), np.float32), _counts(rows),
        )

    @classmethod
    def from_frames(cls, frames: Sequence[DrawFrame | None]) -> FrameColumns:
        """Rows from debug-draw captures (None: a row drawing nothing)."""
        fs = [f if f is not None else DrawFrame() for f in frames]

        def flat(attr: str, shape: tuple[int, ...], dtype: type) -> np.ndarray:
            return np.asarray([x for f in fs for x in getattr(f, attr)], dtype=dtype).reshape(-1, *shape)

        def counts(attr: str) -> np.ndarray:
            return np.array([len(getattr(f, attr)) for f in fs], dtype=np.int64)

        return cls(
            flat("circles", (3,), np.float32), flat("circle_colors", (4,), np.uint8), counts("circles"),
            flat("segments", (2, 2), np.float32), flat("segment_colors", (4,), np.uint8), counts("segments"),
            flat("joints", (4, 2), np.float32), counts("joints"), flat("drives", (4, 2), np.float32), counts("drives"),
            [np.asarray(p, np.float32) for f in fs for p in f.polygons], flat("polygon_colors", (4,), np.uint8),
            counts("polygons"), flat("collisions", (2, 2), np.float32), counts("collisions"),
        )

    @classmethod
    def concat(cls, parts: Sequence[FrameColumns]) -> FrameColumns:
        """The rows of ``parts``, one after the other."""
        if len(parts) == 1:
            return parts[0]
        values: dict[str, Any] = {}
        for name in cls.__dataclass_fields__:
            pieces = [getattr(p, name) for p in parts]
            if name == "polygons":
                values[name] = [x for piece in pieces for x in piece]
            elif name == "style_rows":
                values[name] = None if any(x is None for x in pieces) else np.concatenate(pieces)
            else:
                values[name] = np.concatenate(pieces)
        return cls(**values)


def log_frame_style(recording: rr.RecordingStream, root: str) -> None:
    """Static line widths, draw orders and the joint colors of the debug-draw entities (sent once)."""
    style = {"circles": None, "segments": None, "polygons": None, "joints": pal.PHYSICS_JOINT,
             "drives": pal.PHYSICS_DRIVE, "collisions": pal.PHYSICS_COLLISION}
    for name, color in style.items():
        radius = pal.MEDIUM if name == "joints" else pal.THIN
        colors = None if color is None else [color]
        archetype: rr.AsComponents
        if name == "circles":
            archetype = rr.Ellipses2D.from_fields(line_radii=[radius], draw_order=pal.ORDER_PHYSICS)
        else:
            archetype = rr.LineStrips2D.from_fields(radii=[radius], colors=colors, draw_order=pal.ORDER_PHYSICS + 1)
        recording.log(f"{root}/{name}", archetype, static=True)


def _send_strips(
    recording: rr.RecordingStream, entity: str, indexes: Indexes, strips: np.ndarray, counts: np.ndarray,
    first: np.ndarray,
) -> None:
    """The rows of a strips entity that changed (strips of one length; their style is static)."""
    rows = changed_rows(strips, counts, first)
    flat, per_row = select_rows(strips, counts, rows)
    cols = rr.LineStrips2D.columns(strips=strips_array(flat))
    recording.send_columns(entity, indexes=indexes(np.flatnonzero(rows)), columns=cols.partition(per_row))


def _send_colors(
    recording: rr.RecordingStream, entity: str, archetype: ColumnArchetype, indexes: Indexes, colors: np.ndarray,
    counts: np.ndarray, first: np.ndarray, style_rows: np.ndarray | None,
) -> None:
    """Colors on the rows where they may change (``style_rows``, else compared row by row) and ``first``."""
    rows = changed_rows(colors, counts, first) if style_rows is None else style_rows | first
    flat, per_row = select_rows(colors, counts, rows)
    recording.send_columns(entity, indexes=indexes(np.flatnonzero(rows)),
                           columns=archetype.columns(colors=flat).partition(per_row))


def send_frame_columns(
    recording: rr.RecordingStream, root: str, indexes: Indexes, cols: FrameColumns, first: np.ndarray | None = None,
) -> None:
    """Send the rows of ``cols`` that changed, per entity; ``first`` (R,) bool marks rows always sent (episode
    starts). ``polygons`` and ``collisions`` are sent only when some row has them."""
    n = len(cols)
    first = np.zeros(n, dtype=bool) if first is None else np.asarray(first, dtype=bool)
    if n == 0:
        return
    rows = changed_rows(cols.circles, cols.circle_counts, first)
    circles, per_row = select_rows(cols.circles, cols.circle_counts, rows)
    recording.send_columns(
        f"{root}/circles",
        indexes=indexes(np.flatnonzero(rows)),
        columns=rr.Ellipses2D.columns(
            centers=circles[:, :2], half_sizes=np.repeat(circles[:, 2:], 2, axis=1)
        ).partition(per_row),
    )
    _send_colors(recording, f"{root}/circles", rr.Ellipses2D, indexes, cols.circle_colors, cols.circle_counts, first,
                 cols.style_rows)
    _send_strips(recording, f"{root}/segments", indexes, cols.segments, cols.segment_counts, first)
    _send_colors(recording, f"{root}/segments", rr.LineStrips2D, indexes, cols.segment_colors, cols.segment_counts,
                 first, cols.style_rows)
    _send_strips(recording, f"{root}/joints", indexes, cols.joints, cols.joint_counts, first)
    _send_strips(recording, f"{root}/drives", indexes, cols.drives, cols.drive_counts, first)
    if cols.collision_counts.any():
        _send_strips(recording, f"{root}/collisions", indexes, cols.collisions, cols.collision_counts, first)
    if cols.polygon_counts.any():  # strips of different lengths: every row, as a list
        recording.send_columns(
            f"{root}/polygons",
            indexes=indexes(np.arange(n)),
            columns=rr.LineStrips2D.columns(strips=cols.polygons, colors=cols.polygon_colors).partition(
                cols.polygon_counts
            ),
        )
