"""Reproduce the paper's reward-architecture table (supplement Table 3): MAR vs FAR trained on final states of
expert episodes, tested on states of any time step of other episodes; writes JSON and a bar chart.

    python scripts/reward_table.py --trajectories 50000 --seeds 0 1 --minutes-per-run 6
    python scripts/reward_table.py --quick          # a tiny smoke budget (writes under runs/)

The dataset is built once and cached under ``data/`` (see ``imagine_phys.reward.dataset``).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table

from imagine_phys.reward.dataset import DatasetConfig, default_path, load_or_build
from imagine_phys.reward.encoder import ENCODER_KINDS
from imagine_phys.reward.or_net import OR_NET_RECIPES
from imagine_phys.reward.table import PAPER, RunResult, TableConfig, plot_table, run_table


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trajectories", type=int, default=50_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--max-epochs", type=int, default=100)
    parser.add_argument("--batches-per-epoch", type=int, default=200)
    parser.add_argument("--patience", type=int, default=15)
    parser.add_argument("--minutes-per-run", type=float, default=None, help="wall-clock cap on training per run")
    parser.add_argument("--backend", choices=("kinematic", "physics"), default="kinematic")
    parser.add_argument("--test-states", type=int, default=50_000)
    parser.add_argument("--dataset-seed", type=int, default=0)
    parser.add_argument("--noise", type=float, default=0.3, help="expert move noise of the dataset")
    parser.add_argument("--arenas", type=int, default=500, help="arenas rolled out at once")
    parser.add_argument("--far-shuffle-slots", action="store_true", help="shuffle object slots of FAR's training")
    parser.add_argument("--architectures", nargs="+", default=["mar", "far"], choices=("mar", "far"))
    parser.add_argument("--encoder", choices=ENCODER_KINDS, default=TableConfig.encoder,
                        help="goal encoder of both architectures: the original's lstm, or bag (sums of word vectors)")
    parser.add_argument("--or-net", choices=sorted(OR_NET_RECIPES), default=TableConfig.or_net, help="MAR's OR net")
    parser.add_argument("--restarts", type=int, default=0,
                        help="extra fits from fresh weights while validation F1 < --restart-below (the best is kept)")
    parser.add_argument("--restart-below", type=float, default=TableConfig.restart_below)
    parser.add_argument("--restart-architectures", nargs="+", default=list(TableConfig.restart_architectures),
                        choices=("mar", "far"), help="architectures that get --restarts (the others fit once)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--quick", action="store_true", help="tiny smoke budget (overrides the sizes above)")
    parser.add_argument("--out", type=Path, default=None,
                        help="JSON path (default docs/results/reward_table.json; runs/reward_table_quick.json "
                             "with --quick); the plot goes beside it (.png)")
    parser.add_argument("--per-goal", type=Path, default=None, help="also write per-goal F1 of every run here")
    return parser.parse_args()


def main() -> None:
    args = parse_args()
    logging.basicConfig(level=logging.WARNING)
    torch.set_num_threads(args.threads)
    console = Console(width=150)
    if args.quick:
        args.trajectories, args.seeds, args.max_epochs, args.batches_per_epoch = 1500, [0], 2, 20
        args.test_states, args.minutes_per_run = 2000, 1.0
    out = args.out or (Path("runs/reward_table_quick.json") if args.quick else Path("docs/results/reward_table.json"))
    data_config = DatasetConfig(trajectories=args.trajectories, backend=args.backend, seed=args.dataset_seed,
                                noise=args.noise, arenas=args.arenas)
    start = time.perf_counter()
    dataset, built = load_or_build(data_config)
    path = default_path(data_config)
    console.print(f"dataset {path}: {len(dataset)} trajectories, {'built' if built else 'loaded'} in "
                  f"{time.perf_counter() - start:.1f} s (build time {dataset.manifest['build_seconds']:.1f} s, "
                  f"{path.stat().st_size / 2**20:.0f} MiB)")
    config = TableConfig(
        architectures=tuple(args.architectures), seeds=tuple(args.seeds), max_epochs=args.max_epochs,
        batches_per_epoch=args.batches_per_epoch, patience=args.patience, minutes_per_run=args.minutes_per_run,
        test_states=args.test_states, far_shuffle_slots=args.far_shuffle_slots, encoder=args.encoder,
        or_net=args.or_net, restarts=args.restarts, restart_below=args.restart_below,
        restart_architectures=tuple(args.restart_architectures),
    )
    runs: list[RunResult] = []

    def progress(run: RunResult) -> None:
        runs.append(run)
        fit = run.fit
        console.print(f"{run.architecture} seed {run.seed}: F1 train {run.f1_train:.3f} test {run.f1_test:.3f} | "
                      f"{fit.epochs} epochs (best {fit.best_epoch}, val {fit.best_val_f1:.3f}, {fit.stopped_by}) "
                      f"{fit.seconds:.0f} s + eval {run.eval_seconds:.0f} s"
                      + (f" | fits {', '.join(f'{x:.3f}' for x in fit.fit_scores)}, kept {fit.kept_fit}"
                         if len(fit.fit_scores) > 1 else ""), highlight=False)

    table = run_table(dataset, config, on_run=progress,
                      extra_budget={"command": "python scripts/reward_table.py " + command_line(args),
                                    "dataset_file": str(path)})
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(table, indent=2) + "\n")
    png = plot_table(table, out.with_suffix(".png"))
    if args.per_goal is not None:
        args.per_goal.parent.mkdir(parents=True, exist_ok=True)
        args.per_goal.write_text(json.dumps([{"architecture": r.architecture, "seed": r.seed, "per_goal": r.per_goal}
                                             for r in runs], indent=1) + "\n")
    show(console, table)
    console.print(f"wrote {out} and {png}")


def command_line(args: argparse.Namespace) -> str:
    """The options that produced the numbers, as a command line."""
    parts = [f"--trajectories {args.trajectories}", "--seeds " + " ".join(map(str, args.seeds)),
             f"--max-epochs {args.max_epochs}", f"--batches-per-epoch {args.batches_per_epoch}",
             f"--patience {args.patience}", f"--backend {args.backend}", f"--test-states {args.test_states}",
             f"--dataset-seed {args.dataset_seed}", f"--noise {args.noise}", f"--threads {args.threads}"]
    if args.minutes_per_run is not None:
        parts.append(f"--minutes-per-run {args.minutes_per_run}")
    if args.far_shuffle_slots:
        parts.append("--far-shuffle-slots")
    parts += [f"--encoder {args.encoder}", f"--or-net {args.or_net}"]
    if args.restarts:
        parts.append(f"--restarts {args.restarts} --restart-below {args.restart_below}")
        if sorted(args.restart_architectures) != sorted(TableConfig.restart_architectures):
            parts.append("--restart-architectures " + " ".join(args.restart_architectures))
    if args.quick:
        parts.append("--quick")
    return " ".join(parts)


def show(console: Console, table: dict) -> None:
    """Print mean ± std per architecture next to the paper's numbers."""
    def cell(stat: dict) -> str:
        return "-" if stat["mean"] is None else f"{stat['mean']:.2f} ± {stat['std']:.2f}"

    out = Table(title="Reward function F1 (macro over goals)")
    for column in ("arch", "train", "test", "paper train", "paper test", "type1", "type2", "type3", "type4", "type5"):
        out.add_column(column)
    for arch in ("mar", "far"):
        if arch not in table:
            continue
        row = table[arch]
        paper = PAPER[arch]
        out.add_row(arch.upper(), cell(row["f1_train"]), cell(row["f1_test"]),
                    "{:.2f} ± {:.2f}".format(*paper["f1_train"]), "{:.2f} ± {:.2f}".format(*paper["f1_test"]),
                    *(cell(row["by_type"][t]) for t in ("type1", "type2", "type3", "type4", "type5")))
    console.print(out)


if __name__ == "__main__":
    main()
