"""``imagine-phys sweep CONFIG.toml``: seeds × conditions as Ray Tune trials (or sequentially), then a summary."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from imagine_phys.experiments.sweep import SweepSpec

HELP = "Run a sweep (conditions × seeds, one resumable run directory per trial) on Ray Tune, then aggregate it."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="sweep spec (TOML; see configs/sweeps/)")
    parser.add_argument("--address", default=None,
                        help="Ray cluster address (e.g. auto or ray://head:10001); default: a local Ray here")
    parser.add_argument("--sequential", action="store_true", help="no Ray: run the trials one after another here")
    parser.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
    parser.add_argument("--out", type=Path, default=None, help="sweep directory (default: the spec's out)")
    parser.add_argument("--report", type=Path, default=None,
                        help="where to write summary.md/json and curves.png (default: the sweep directory)")
    parser.add_argument("--dry-run", action="store_true", help="list the trials and their state, run nothing")
    parser.add_argument("--no-report", action="store_true", help="run only, no aggregation")


def run(args: argparse.Namespace) -> int:
    from imagine_phys.experiments.sweep import SweepError, load_spec, run_sweep, trial_state

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        spec = load_spec(args.config, out=args.out)
        trials = spec.trials()
    except (SweepError, OSError) as err:
        print(f"imagine-phys sweep: {err}", file=sys.stderr)
        return 2
    if args.dry_run:
        for trial in trials:
            print(f"{trial.name:32s} {trial_state(trial).value:8s} {trial.run_dir}")
        return 0
    try:
        result = run_sweep(spec, sequential=args.sequential, address=args.address, num_cpus=args.num_cpus,
                           notify=print)
    except SweepError as err:
        print(f"imagine-phys sweep: {err}", file=sys.stderr)
        return 2
    for outcome in result.outcomes:
        last = outcome.last
        extra = f"SR test {last['sr_test']:.2f}" if isinstance(last.get("sr_test"), float) else ""
        print(f"{outcome.name:32s} {outcome.status:8s} {outcome.epochs_done} epochs {extra}"
              + (f"  {outcome.error}" if outcome.error else ""))
    if not args.no_report:
        print(write_sweep_report(spec, args.report or spec.out))
    return 1 if result.failed else 0


def write_sweep_report(spec: SweepSpec, out: Path) -> str:
    """Aggregate a sweep's run directories by condition into ``out``."""
    from imagine_phys.experiments.aggregate import summarize
    from imagine_phys.experiments.reports import write_condition_report
    from imagine_phys.experiments.runs import by_condition, find_runs, group_runs

    runs = find_runs([spec.out])
    groups = group_runs(runs, by_condition())
    order = [c.name for c in spec.conditions]
    groups = {name: groups[name] for name in order if name in groups}
    budget = [f"preset `{spec.preset}`", f"base overrides `{dict(spec.base)}`", f"seeds {list(spec.seeds)}"]
    budget += [f"`{c.name}`: `{dict(c.overrides)}`" for c in spec.conditions]
    minutes = summarize([sum(r.get("seconds", 0.0) for r in run.rows) / 60 for run in runs])
    engine = json.loads((spec.out / "sweep.json").read_text()).get("last_engine", "?") if (
        spec.out / "sweep.json").exists() else "?"
    budget += [f"engine: {engine}, {spec.cpus_per_trial:g} CPU (= torch threads) per trial; training time per run "
               f"{minutes.format(1)} min (sum of its epochs' wall time, machine shared)"]
    return write_condition_report(groups, out, title=f"Sweep `{spec.name}`", budget=budget)


def main(argv: list[str] | None = None) -> int:
    """``python -m imagine_phys.sweep_cli`` (the same as ``imagine-phys sweep``)."""
    parser = argparse.ArgumentParser(prog="imagine-phys sweep", description=HELP)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
