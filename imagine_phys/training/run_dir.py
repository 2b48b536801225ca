"""A run directory on disk: config, per-epoch metrics (CSV and JSONL) and atomically written checkpoints.

Layout::

    RUN_DIR/config.json         the full training config (written once, checked on --resume)
    RUN_DIR/metrics.jsonl       one JSON object per epoch
    RUN_DIR/metrics.csv         the same rows as CSV (columns fixed by the first row)
    RUN_DIR/checkpoint.pt       the latest checkpoint (written to a temporary file, then renamed)
"""

from __future__ import annotations

import csv
import io
import json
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
        """Write the config; refuse to overwrite another run's unless resuming (which may change epochs/device)."""
        self.path.mkdir(parents=True, exist_ok=True)
        target = self.path / CONFIG_FILE
        if target.exists() and not resume:
            raise RunDirError(f"{self.path} holds a run: pass --resume to continue it, or pick another --out")
        atomic_write_bytes(target, json.dumps(config, indent=2, sort_keys=True).encode())

    def read_config(self) -> dict[str, Any]:
        target = self.path / CONFIG_FILE
        if not target.exists():
            raise RunDirError(f"{self.path} is not a run directory (no {CONFIG_FILE})")
        return json.loads(target.read_text())

    def append_metrics(self, row: Mapping[str, Any]) -> None:
        """Append one epoch's metrics to the JSONL and CSV files."""
        self.path.mkdir(parents=True, exist_ok=True)
        with open(self.path / METRICS_JSONL, "a") as handle:
            handle.write(json.dumps(row, sort_keys=True) + "\n")
        csv_path = self.path / METRICS_CSV
        new = not csv_path.exists()
        with open(csv_path, "a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=sorted(row) if new else _csv_header(csv_path),
                                    extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow({k: _scalar(v) for k, v in row.items()})

    def read_metrics(self) -> list[dict[str, Any]]:
        path = self.path / METRICS_JSONL
        if not path.exists():
            return []
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

    def truncate_metrics(self, epochs_done: int) -> None:
        """Drop metric rows past the checkpoint (a run killed after logging but before checkpointing)."""
        rows = [r for r in self.read_metrics() if r.get("epoch", 0) < epochs_done]
        for name in (METRICS_JSONL, METRICS_CSV):
            (self.path / name).unlink(missing_ok=True)
        for row in rows:
            self.append_metrics(row)

    def save_checkpoint(self, state: Mapping[str, Any]) -> None:
        """Atomically write the checkpoint (anything torch.save can serialise)."""
        buffer = io.BytesIO()
        torch.save(dict(state), buffer)
        atomic_write_bytes(self.checkpoint_path, buffer.getvalue())

    def load_checkpoint(self, map_location: str | torch.device = "cpu") -> dict[str, Any]:
        if not self.has_checkpoint():
            raise RunDirError(f"{self.path} has no checkpoint to resume from")
        return torch.load(self.checkpoint_path, map_location=map_location, weights_only=False)


def _csv_header(path: Path) -> list[str]:
    with open(path, newline="") as handle:
        return next(csv.reader(handle))


def _scalar(value: Any) -> Any:
    return json.dumps(value) if isinstance(value, (dict, list, tuple)) else value
