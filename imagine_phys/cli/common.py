"""What every subcommand shares: a one-line usage error and strict JSON on stdout. Light: no torch, no numpy."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any


class CliError(Exception):
    """A request that cannot be carried out; :func:`imagine_phys.cli.main` prints it as one line and exits 2."""


def strict(value: Any) -> Any:
    """``value`` with every non-finite float as None, so the JSON is strict (``null``, never ``NaN``)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", None) == 0:  # numpy/torch scalars
        return strict(value.item())
    return value


def dumps(value: Any) -> str:
    """One line of strict JSON."""
    return json.dumps(strict(value), allow_nan=False)


def check_writable_dir(path: Path, flag: str) -> None:
    """Refuse a directory that cannot be created or written, before anything is written there."""
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise CliError(f"{flag} {path}: {probe} is a file, not a directory; pick another {flag}")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise CliError(f"{flag} {path}: {probe} is not writable; pick another {flag}")
