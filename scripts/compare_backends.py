"""Kinematic vs physics: train the same agent config and seeds on both backends, evaluate every policy on both
(the transfer matrix of SR per generalization type), measure env speed and behaviour, write a Markdown report.

    python scripts/compare_backends.py --epochs 3 --episodes-per-epoch 120 --set reward_update_every=120 \
        --seeds 0,1 --report docs/results/backend_comparison          # Ray Tune if installed, else sequential

Run directories go to --out (resumable: rerunning skips finished runs and cached evaluations). The logic lives in
``imagine_phys.experiments.compare``.

From the imagination studies instead (nothing trained; one condition's finished trials of each backend's sweep; the
evaluations are cached in REPORT/eval, to be committed with the report, so that later trials add to them):

    python scripts/compare_backends.py --report docs/results/backend_comparison/study --condition cgh \
        --from-study configs/sweeps/imagination_kinematic_bag.toml=~/runs/imagination_kinematic_bag \
        --from-study configs/sweeps/imagination_physics.toml=~/runs/imagination_physics
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
from pathlib import Path

from imagine_phys.cli.script_args import parse_seeds, parse_set
from imagine_phys.experiments.compare import CompareSpec, collect, train_all
from imagine_phys.experiments.compare_report import write_comparison_report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", choices=("quick", "paper"), default="quick")
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--episodes-per-epoch", type=int, default=None)
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="another config override (LoopConfig field, or section.field), repeatable")
    parser.add_argument("--seeds", type=parse_seeds, default=(0, 1), help="e.g. 0,1 or 0-4")
    parser.add_argument("--out", type=Path, default=Path("runs/compare_backends"), help="run directories")
    parser.add_argument("--report", type=Path, default=Path("docs/results/backend_comparison"))
    parser.add_argument("--eval-episodes-per-goal", type=int, default=2)
    parser.add_argument("--behaviour-episodes-per-goal", type=int, default=1)
    parser.add_argument("--sequential", action="store_true", help="no Ray")
    parser.add_argument("--address", default=None, help="Ray cluster address")
    parser.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray")
    parser.add_argument("--no-train", action="store_true", help="report on the runs already in --out")
    parser.add_argument("--from-study", action="append", default=[], metavar="SWEEP.toml=RUNS_DIR",
                        type=parse_study, help="compare this sweep's finished trials (repeat once per backend); "
                        "nothing is trained")
    parser.add_argument("--condition", default="cgh", help="with --from-study: the condition compared")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    overrides = parse_set(args.set)
    overrides.update({k: v for k, v in {"epochs": args.epochs, "episodes_per_epoch": args.episodes_per_epoch}.items()
                      if v is not None})
    spec = CompareSpec(preset=args.preset, overrides=overrides, seeds=args.seeds, out=args.out,
                       eval_episodes_per_goal=args.eval_episodes_per_goal,
                       behaviour_episodes_per_goal=args.behaviour_episodes_per_goal,
                       studies=tuple(args.from_study), condition=args.condition,
                       cache=args.report / "eval" if args.from_study else None)
    if not args.no_train and not args.from_study:
        result = train_all(spec, sequential=args.sequential, address=args.address, num_cpus=args.num_cpus,
                           notify=print)
        for outcome in result.failed:
            print(f"{outcome.name} failed: {outcome.error}", file=sys.stderr)
    comparison = collect(spec, notify=print)
    given = [a for a in (sys.argv[1:] if argv is None else argv) if a != "--no-train"]  # the command that trains
    command = "python scripts/compare_backends.py " + shlex.join(given)
    report = write_comparison_report(comparison, args.report, command=command)
    print(report.read_text())
    print(f"wrote {report}")
    return 0


def parse_study(text: str) -> tuple[Path, Path]:
    """``SWEEP.toml=RUNS_DIR`` as two paths (``~`` expanded)."""
    spec, sep, runs = text.partition("=")
    if not sep or not spec or not runs:
        raise argparse.ArgumentTypeError(f"expected SWEEP.toml=RUNS_DIR, got {text!r}")
    return Path(spec).expanduser(), Path(runs).expanduser()


if __name__ == "__main__":
    sys.exit(main())
