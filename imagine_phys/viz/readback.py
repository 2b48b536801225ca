"""Reading recordings back (tests, checks): chunks of an ``.rrd`` file grouped by entity and component.

Built on ``rerun.chunk.RrdReader``; ``rerun rrd verify`` is run through the bundled binary.
"""

from __future__ import annotations

import bisect
import subprocess
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
from rerun.chunk import RrdReader

from imagine_phys.viz.viewer import rerun_binary

#: Arrow columns of a chunk that are not components.
_CONTROL_PREFIX = "rerun."


@dataclass
class Column:
    """One component of one entity: its values per row and the row's time on each timeline."""

    values: list[Any] = field(default_factory=list)
    times: dict[str, list[Any]] = field(default_factory=dict)
    static: bool = False

    def __len__(self) -> int:
        return len(self.values)

    def sorted_by(self, timeline: str) -> list[Any]:
        """Values ordered by ``timeline`` (stable for equal times)."""
        order = sorted(range(len(self.values)), key=lambda i: self.times[timeline][i])
        return [self.values[i] for i in order]

    def latest_at(self, timeline: str, times: Iterable[Any]) -> list[Any]:
        """The value in effect at each of ``times``, as the viewer resolves it: the latest row at or before it on
        ``timeline`` (the last one sent among rows of equal time); None before the first row."""
        order = sorted(range(len(self.values)), key=lambda i: self.times[timeline][i])
        keys = [self.times[timeline][i] for i in order]
        out = []
        for t in times:
            j = bisect.bisect_right(keys, t)
            out.append(self.values[order[j - 1]] if j else None)
        return out


def read_columns(path: str | Path) -> dict[str, dict[str, Column]]:
    """``{entity path: {"Archetype:field": Column}}`` for every chunk of the file (entity paths without the
    leading slash; static components have ``static=True`` and no times; ``duration`` timelines such as
    ``sim_time`` in float seconds, timestamps in integer nanoseconds)."""
    out: dict[str, dict[str, Column]] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        entity = str(chunk.entity_path).lstrip("/")
        batch = chunk.to_record_batch()
        names = batch.schema.names
        timelines = [n for n in names if ":" not in n and not n.startswith(_CONTROL_PREFIX)]
        components = [n for n in names if ":" in n]
        data = {n: _python_values(batch.column(n)) for n in timelines + components}
        for comp in components:
            column = out.setdefault(entity, {}).setdefault(comp, Column(static=bool(chunk.is_static)))
            rows = [i for i, v in enumerate(data[comp]) if v is not None]
            column.values.extend(data[comp][i] for i in rows)
            for timeline in timelines:
                column.times.setdefault(timeline, []).extend(data[timeline][i] for i in rows)
    return out


def _python_values(array: pa.Array) -> list[Any]:
    """Python values of a column; durations as float seconds, timestamps as int nanoseconds."""
    if pa.types.is_duration(array.type):
        return [None if v is None else v / 1e9 for v in array.cast(pa.int64()).to_pylist()]
    if pa.types.is_timestamp(array.type):
        return array.cast(pa.int64()).to_pylist()
    return array.to_pylist()


def verify(path: str | Path) -> subprocess.CompletedProcess[str]:
    """``rerun rrd verify PATH`` (exit status 0 when the file is valid)."""
    return subprocess.run([rerun_binary(), "rrd", "verify", str(path)], capture_output=True, text=True, check=False)
