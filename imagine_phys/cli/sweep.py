"""``imagine-phys sweep CONFIG.toml``: seeds × conditions as Ray Tune trials (or sequentially), then a summary.

Running the trials is :func:`imagine_phys.experiments.sweep.run_sweep`; the summary is
:func:`imagine_phys.experiments.sweep_report.write_sweep_report`.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

HELP = "Run a sweep (conditions × seeds, one resumable run directory per trial) on Ray Tune, then aggregate it."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``sweep``."""
    parser.add_argument("config", type=Path, help="sweep spec (TOML; see configs/sweeps/)")
    parser.add_argument("--address", default=None,
                        help="Ray cluster address (e.g. auto or ray://head:10001); default: a local Ray here")
    parser.add_argument("--sequential", action="store_true", help="no Ray: run the trials one after another here")
    parser.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
    parser.add_argument("--out", type=Path, default=None, help="sweep directory (default: the spec's out)")
    parser.add_argument("--results", type=Path, default=None,
                        help="results directory whose trials/<trial>/ copies of finished trials count as finished, "
                             "so they are not run again (default: the spec's results, if any)")
    parser.add_argument("--report", type=Path, default=None,
                        help="where to write summary.md/json and curves.png (default: the sweep directory)")
    parser.add_argument("--dry-run", action="store_true", help="list the trials and their state, run nothing")
    parser.add_argument("--no-report", action="store_true", help="run only, no aggregation")


def run(args: argparse.Namespace) -> int:
    """``sweep`` from parsed arguments: exit 1 when a trial failed, 2 for a spec that cannot be run."""
    from imagine_phys.experiments.sweep import run_sweep
    from imagine_phys.experiments.sweep_report import write_sweep_report
    from imagine_phys.experiments.sweep_spec import SweepError, check_trial, finished_dir, load_spec, trial_state

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        spec = load_spec(args.config, out=args.out, results=args.results)
        trials = spec.trials()
        if args.dry_run:
            for trial in trials:
                check_trial(trial)
    except (SweepError, OSError) as err:
        print(f"imagine-phys sweep: {err}", file=sys.stderr)
        return 2
    if args.dry_run:
        for trial in trials:
            where = finished_dir(trial) or trial.run_dir
            state = "done (stored results)" if where != trial.run_dir else trial_state(trial).value
            print(f"{trial.name:32s} {state:21s} {where}")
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
              + (f"  {outcome.error}" if outcome.error else "")
              + (f"  (stored results: {outcome.run_dir})" if outcome.stored else ""))
    if not args.no_report:
        print(write_sweep_report(spec, args.report or spec.out))
    return 1 if result.failed else 0
