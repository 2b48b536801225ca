"""A finished (or partly finished) sweep's report: its run directories aggregated by condition, with its budget."""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path

from imagine_phys.experiments.aggregate import summarize
from imagine_phys.experiments.reports import write_condition_report
from imagine_phys.experiments.runs import RunRecord, by_condition, find_runs, group_runs, load_run
from imagine_phys.experiments.sweep_spec import SweepSpec, finished_dir, is_stored


def write_sweep_report(
    spec: SweepSpec, out: Path, *, runs: Sequence[RunRecord] | None = None, reference: str | None = None
) -> str:
    """Aggregate a sweep's run directories by condition (in the spec's order) into ``out``; returns the summary's
    Markdown text. ``runs`` defaults to every run under the spec's out, a trial finished only in the spec's stored
    results counted from its stored copy (a study report passes its finished trials only); ``reference`` (the Welch
    tests' baseline) to the first condition present."""
    runs = default_runs(spec) if runs is None else list(runs)
    groups = group_runs(runs, by_condition())
    order = [c.name for c in spec.conditions]
    groups = {name: groups[name] for name in order if name in groups}
    budget = [f"preset `{spec.preset}`", f"base overrides `{dict(spec.base)}`", f"seeds {list(spec.seeds)}"]
    budget += [f"`{c.name}`: `{dict(c.overrides)}`" for c in spec.conditions]
    minutes = summarize([sum(r.get("seconds", 0.0) for r in run.rows) / 60 for run in runs])
    budget += [f"engine: {_engine(spec.out, out)}, {spec.cpus_per_trial:g} CPU (= torch threads) per trial; training "
               f"time per run {minutes.format(1)} min (sum of its epochs' wall time, machine shared)"]
    return write_condition_report(groups, out, title=f"Sweep `{spec.name}`", budget=budget,
                                  reference=reference if reference in groups else None)


def default_runs(spec: SweepSpec) -> list[RunRecord]:
    """Every run under the spec's out, where a trial is finished only in its stored copy that copy instead."""
    stored = {t.run_dir: t for t in spec.trials() if is_stored(t)}
    runs = [r for r in find_runs([spec.out]) if r.path not in stored]
    return runs + [load_run(path) for path in (finished_dir(t) for t in stored.values()) if path is not None]


def _engine(sweep_dir: Path, report_dir: Path) -> str:
    """The sweep's last engine, from its ``sweep.json`` (copied into a separate report's directory, so that a report
    rewritten after the run directories are gone still knows it), else from the report's copy."""
    source, copy = sweep_dir / "sweep.json", report_dir / "sweep.json"
    if source.exists() and source.resolve() != copy.resolve():
        report_dir.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, copy)
    return _last_engine(sweep_dir if source.exists() else report_dir)


def _last_engine(sweep_dir: Path) -> str:
    """The engine (ray or sequential) the sweep last ran on, from its ``sweep.json``; ``?`` when unknown."""
    path = sweep_dir / "sweep.json"
    engine = json.loads(path.read_text()).get("last_engine") if path.exists() else None
    return str(engine) if engine else "?"
