"""A run directory on disk: config, per-epoch metrics (CSV and JSONL) and atomically written checkpoints.

Layout::

    RUN_DIR/config.json         the full training config (written once, checked on --resume)
    RUN_DIR/metrics.jsonl       one JSON object per epoch; ``epoch`` is the number of epochs completed (1 first)
    RUN_DIR/metrics.csv         the same rows as CSV (columns fixed by the first row)
    RUN_DIR/checkpoint.pt       the latest checkpoint (written to a temporary file, then renamed)

A run directory holds a run once it has a checkpoint: before that (a run killed in its first epoch) a fresh start
may reuse it.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

CONFIG_FILE = "config.json"
METRICS_JSONL = "metrics.jsonl"
METRICS_CSV = "metrics.csv"
CHECKPOINT_FILE = "checkpoint.pt"
RUN_FILES = (CONFIG_FILE, METRICS_JSONL, METRICS_CSV, CHECKPOINT_FILE)

logger = logging.getLogger(__name__)


class RunDirError(RuntimeError):
    """A run directory that cannot be used as asked (e.g. a different config on resume)."""


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a crash leaves either the old file or the new one, never half of one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class RunDir:
    """Owns one run directory: writes config, metrics rows and checkpoints; reads them back to resume."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    @property
    def checkpoint_path(self) -> Path:
        return self.path / CHECKPOINT_FILE

    def has_checkpoint(self) -> bool:
        return self.checkpoint_path.exists()

    def write_config(self, config: Mapping[str, Any], *, resume: bool) -> None:
        """Write the config; refuse to overwrite another run's unless resuming (which may change epochs/device).

        A directory without a checkpoint holds no run yet: a fresh start overwrites its config and drops the metric
        rows of the epoch that never reached a checkpoint.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        target = self.path / CONFIG_FILE
        if target.exists() and not resume:
            if self.has_checkpoint():
                raise RunDirError(f"{self.path} holds a run: pass --resume to continue it, or pick another --out")
            for name in (METRICS_JSONL, METRICS_CSV):
                (self.path / name).unlink(missing_ok=True)
        atomic_write_bytes(target, json.dumps(config, indent=2, sort_keys=True).encode())

    def read_config(self) -> dict[str, Any]:
        target = self.path / CONFIG_FILE
        if not target.exists():
            raise RunDirError(f"{self.path} is not a run directory (no {CONFIG_FILE})")
        try:
            return json.loads(target.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise RunDirError(f"{target} cannot be read ({_reason(err)}): restore it, or train into a new --out") \
                from None

    def append_metrics(self, row: Mapping[str, Any]) -> None:
        """Append one epoch's metrics to the JSONL and CSV files."""
        self.path.mkdir(parents=True, exist_ok=True)
        with open(self.path / METRICS_JSONL, "a") as handle:
            handle.write(json.dumps(row, sort_keys=True) + "\n")
        csv_path = self.path / METRICS_CSV
        new = not csv_path.exists() or csv_path.stat().st_size == 0
        with open(csv_path, "a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=sorted(row) if new else _csv_header(csv_path),
                                    extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow({k: _scalar(v) for k, v in row.items()})

    def read_metrics(self) -> list[dict[str, Any]]:
        """The metric rows; a partial last line (an append cut short by a kill) is dropped, other bad lines refused."""
        path = self.path / METRICS_JSONL
        if not path.exists():
            return []
        lines = path.read_text().splitlines()
        rows = []
        for number, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                if number == len(lines):
                    logger.warning("%s: dropped a partial last line (an append cut short)", path)
                    break
                raise RunDirError(f"{path} line {number} is not JSON: fix or remove that line") from None
        return rows

    def truncate_metrics(self, epochs_done: int) -> None:
        """Keep the first ``epochs_done`` rows (drop those of an epoch that never reached the checkpoint).

        Each file is rewritten whole and renamed into place, so a kill here leaves the old file or the new one.
        """
        rows = self.read_metrics()[:epochs_done]
        jsonl = "".join(json.dumps(row, sort_keys=True) + "\n" for row in rows)
        atomic_write_bytes(self.path / METRICS_JSONL, jsonl.encode())
        atomic_write_bytes(self.path / METRICS_CSV, _csv_text(rows).encode())

    def remove_stale_temps(self) -> list[Path]:
        """Delete temporary files that a killed atomic write left behind (``.checkpoint.pt.*.tmp`` and the like)."""
        stale = [p for name in RUN_FILES for p in self.path.glob(f".{name}.*.tmp") if p.is_file()]
        for path in stale:
            path.unlink(missing_ok=True)
            logger.info("removed %s (left by an interrupted write)", path)
        return stale

    def save_checkpoint(self, state: Mapping[str, Any]) -> None:
        """Atomically write the checkpoint (anything torch.save can serialise)."""
        buffer = io.BytesIO()
        torch.save(dict(state), buffer)
        atomic_write_bytes(self.checkpoint_path, buffer.getvalue())

    def load_checkpoint(self, map_location: str | torch.device = "cpu") -> dict[str, Any]:
        """The checkpoint; a missing, empty, truncated or foreign file is a :class:`RunDirError` naming it."""
        path = self.checkpoint_path
        if not self.has_checkpoint():
            raise RunDirError(f"{self.path} has no {CHECKPOINT_FILE}: no epoch of it has completed")
        try:
            state = torch.load(path, map_location=map_location, weights_only=False)
        except Exception as err:  # torch raises many kinds for a damaged file (EOFError, RuntimeError, pickle's)
            size = path.stat().st_size
            what = "it is empty" if size == 0 else f"{size} bytes, truncated or not a checkpoint: {_reason(err)}"
            raise RunDirError(f"{path} cannot be read ({what}); restore it from a copy, or train into a new --out") \
                from None
        if not isinstance(state, dict) or "epoch" not in state:
            raise RunDirError(f"{path} is not a checkpoint of imagine-phys train (a {type(state).__name__}); "
                              f"restore it from a copy, or train into a new --out")
        return state


def _csv_header(path: Path) -> list[str]:
    with open(path, newline="") as handle:
        return next(csv.reader(handle))


def _csv_text(rows: list[dict[str, Any]]) -> str:
    """The CSV file of ``rows`` as :meth:`RunDir.append_metrics` writes it (header from the first row)."""
    if not rows:
        return ""
    buffer = io.StringIO(newline="")
    writer = csv.DictWriter(buffer, fieldnames=sorted(rows[0]), extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _scalar(v) for k, v in row.items()})
    return buffer.getvalue()


def _reason(err: BaseException) -> str:
    """An exception as one short line."""
    text = str(err).strip().splitlines()
    first = text[0].split(". ")[0].rstrip(".")[:100] if text else ""
    return f"{type(err).__name__}: {first}" if first else type(err).__name__


def _scalar(value: Any) -> Any:
    return json.dumps(value) if isinstance(value, (dict, list, tuple)) else value
