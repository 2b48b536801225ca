"""Run directories as records for analysis: config, metric rows, and the sweep condition that produced them.

A sweep writes ``sweep_trial.json`` (condition name, seed) beside a trial's ``config.json``; runs trained by hand
have none and are labelled from their config (e.g. by ``loop.imagination``) instead.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from imagine_phys.training.run_dir import CONFIG_FILE, METRICS_JSONL

TRIAL_FILE = "sweep_trial.json"
#: Folders never searched for runs (Ray Tune's own bookkeeping).
SKIP_DIRS = frozenset({"_ray", ".ray"})


@dataclass(frozen=True)
class RunRecord:
    """One run directory read back: its config (as stored), metric rows and sweep condition (if any)."""

    path: Path
    config: dict[str, Any]
    rows: list[dict[str, Any]]
    condition: str | None = None

    @property
    def seed(self) -> int:
        return int(self.config["loop"]["seed"])

    @property
    def epochs_done(self) -> int:
        return len(self.rows)

    def value(self, dotted: str) -> Any:
        """A config value by dotted path, e.g. ``"loop.imagination"`` or ``"ddpg.architecture"``."""
        return config_value(self.config, dotted)


def config_value(config: dict[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(f"config has no {dotted!r}")
        node = node[part]
    return node


def load_run(path: str | Path) -> RunRecord:
    """Read one run directory (config.json, metrics.jsonl, sweep_trial.json when present)."""
    path = Path(path)
    config = json.loads((path / CONFIG_FILE).read_text())
    metrics = path / METRICS_JSONL
    rows = [json.loads(line) for line in metrics.read_text().splitlines() if line.strip()] if metrics.exists() else []
    trial = path / TRIAL_FILE
    condition = json.loads(trial.read_text()).get("condition") if trial.exists() else None
    return RunRecord(path, config, rows, condition)


def find_runs(paths: Iterable[str | Path]) -> list[RunRecord]:
    """Every run directory at or below ``paths`` (sorted by path), skipping Ray's folders and empty runs."""
    found: set[Path] = set()
    for root in map(Path, paths):
        if (root / CONFIG_FILE).exists():
            found.add(root)
            continue
        for config in root.rglob(CONFIG_FILE):
            if not SKIP_DIRS.intersection(config.relative_to(root).parts):
                found.add(config.parent)
    return [r for r in (load_run(p) for p in sorted(found)) if r.rows]


def group_runs(runs: Sequence[RunRecord], key: Callable[[RunRecord], str]) -> dict[str, list[RunRecord]]:
    """Runs grouped by ``key(run)``, groups in order of first appearance."""
    groups: dict[str, list[RunRecord]] = {}
    for run in runs:
        groups.setdefault(key(run), []).append(run)
    return groups


def by_config(*dotted: str) -> Callable[[RunRecord], str]:
    """A grouping key from config values: ``by_config("loop.imagination", "loop.imagination_from_epoch")``."""

    def key(run: RunRecord) -> str:
        return "/".join(str(run.value(d)) for d in dotted)

    return key


def by_condition(fallback: Callable[[RunRecord], str] | None = None) -> Callable[[RunRecord], str]:
    """The sweep condition of each run, or ``fallback(run)`` (default: the run directory's name) without one."""

    def key(run: RunRecord) -> str:
        if run.condition is not None:
            return run.condition
        return fallback(run) if fallback is not None else run.path.name

    return key
