"""What machine a result was measured on, for the JSON that benchmarks and experiments write."""

from __future__ import annotations

import platform
from collections.abc import Sequence
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux), else what :mod:`platform` knows (often only the ISA).

    Seeded float results and speeds differ between CPUs, so every stored result names its CPU."""
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8")
    except OSError:
        return platform.processor() or platform.machine() or "unknown"
    return next((line.split(":", 1)[1].strip() for line in text.splitlines() if line.startswith("model name")),
                platform.processor() or platform.machine() or "unknown")


def provenance(script: str, argv: Sequence[str]) -> dict[str, str]:
    """``{"cpu", "command"}`` for a script's JSON: the CPU it ran on and the command line that reproduces it."""
    return {"cpu": cpu_model(), "command": " ".join(["python", f"scripts/{script}.py", *argv])}
