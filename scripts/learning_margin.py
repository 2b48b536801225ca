"""Margin of the suite's learning test across seeds and float kernels, with broken agents as controls.

A seeded learning curve is not portable across instruction sets: the same seed gives another curve on an AVX2-only
CPU than on one with AVX-512 or AMX. This runs the test's setup (``go_sanity_config``: ``quick`` on Go goals, oracle
reward) for several seeds under several kernel sets, each run in its own process with the kernel chosen by
environment variables before torch loads, plus two broken agents (actor and critic frozen; critic frozen), and
prints the Go success rate after each epoch::

    python scripts/learning_margin.py --seeds 0 1 2 3 4 --kernels native avx2 default --jobs 2

The test checks the mean of ``--group`` seeds: a bar holds when every such mean of healthy runs under one kernel
set ends at or above it, and every mean of a broken agent's runs ends below it. Results go to
``docs/results/learning_margin.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from itertools import combinations
from pathlib import Path

import numpy as np

#: Environment variables that pin torch's, MKL's and oneDNN's kernels to one instruction set.
KERNEL_SETS: dict[str, dict[str, str]] = {
    "native": {},
    "avx2": {"ATEN_CPU_CAPABILITY": "avx2", "MKL_ENABLE_INSTRUCTIONS": "AVX2", "ONEDNN_MAX_CPU_ISA": "AVX2"},
    "default": {"ATEN_CPU_CAPABILITY": "default", "MKL_ENABLE_INSTRUCTIONS": "AVX", "ONEDNN_MAX_CPU_ISA": "AVX"},
}

#: Conditions: a healthy agent and two broken ones that a learning threshold must tell apart from it.
CONDITIONS = ("healthy", "critic_frozen", "untrained")


def run_one(seed: int, condition: str, epochs: int, episodes_per_epoch: int) -> dict:
    """Train one seed of the test's setup in this process; the Go SR after each epoch."""
    import torch

    from imagine_phys.training.config import go_sanity_config
    from imagine_phys.training.loop import Trainer

    torch.set_num_threads(1)
    config = go_sanity_config(seed=seed, epochs=epochs, episodes_per_epoch=episodes_per_epoch)
    if condition == "critic_frozen":
        config = replace(config, ddpg=replace(config.ddpg, critic_lr=0.0))
    elif condition == "untrained":
        config = replace(config, ddpg=replace(config.ddpg, critic_lr=0.0, actor_lr=0.0))
    start = time.perf_counter()
    trainer = Trainer(config)
    try:
        rows = [trainer.train_epoch() for _ in range(epochs)]
    finally:
        trainer.close()
    return {"sr_go": [r["sr_go"] for r in rows], "seconds": time.perf_counter() - start,
            "cpu_capability": torch.backends.cpu.get_cpu_capability()}


def launch(seed: int, kernel: str, condition: str, args: argparse.Namespace) -> dict:
    """One run in a fresh process under ``kernel``'s environment."""
    env = {**os.environ, **KERNEL_SETS[kernel]}
    cmd = [sys.executable, __file__, "--worker", "--seeds", str(seed), "--condition", condition,
           "--epochs", str(args.epochs), "--episodes-per-epoch", str(args.episodes_per_epoch)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"seed {seed} {kernel} {condition} failed:\n{done.stderr[-2000:]}")
    return {"seed": seed, "kernel": kernel, "condition": condition, **json.loads(done.stdout.splitlines()[-1])}


def summarise(results: list[dict], group: int = 3) -> dict:
    """Final SRs of single runs and of ``group``-seed means (what the test checks): the lowest healthy mean under
    any one kernel set, the highest mean of any broken agent, and the highest healthy mean after the first epoch."""

    def means(runs: list[dict], epoch: int) -> list[float]:
        return [float(np.mean([r["sr_go"][epoch] for r in combo])) for combo in combinations(runs, group)]

    healthy = [r for r in results if r["condition"] == "healthy"]
    kernels = dict.fromkeys(r["kernel"] for r in healthy)
    by_kernel = {k: [r for r in healthy if r["kernel"] == k] for k in kernels}
    controls = {c: [r for r in results if r["condition"] == c] for c in CONDITIONS[1:]}
    return {
        "healthy_final_min": min((r["sr_go"][-1] for r in healthy), default=None),
        "control_final_max": max((r["sr_go"][-1] for c in controls.values() for r in c), default=None),
        "healthy_final_by_kernel": {k: sorted(r["sr_go"][-1] for r in runs) for k, runs in by_kernel.items()},
        f"healthy_{group}_seed_mean_final_min": min((m for runs in by_kernel.values() for m in means(runs, -1)),
                                                    default=None),
        f"healthy_{group}_seed_mean_first_epoch_max": max((m for runs in by_kernel.values() for m in means(runs, 0)),
                                                          default=None),
        f"control_{group}_seed_mean_final_max": max((m for runs in controls.values() for m in means(runs, -1)),
                                                    default=None),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--kernels", nargs="+", choices=tuple(KERNEL_SETS), default=list(KERNEL_SETS))
    parser.add_argument("--controls", nargs="*", choices=CONDITIONS[1:], default=list(CONDITIONS[1:]),
                        help="broken agents to run (native kernels, every seed)")
    parser.add_argument("--epochs", type=int, default=4)
    parser.add_argument("--episodes-per-epoch", type=int, default=120)
    parser.add_argument("--jobs", type=int, default=2, help="runs side by side (one CPU thread each)")
    parser.add_argument("--group", type=int, default=3, help="seeds whose mean the test checks")
    parser.add_argument("--out", type=Path, default=Path("docs/results/learning_margin.json"))
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--condition", default="healthy", choices=CONDITIONS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(run_one(args.seeds[0], args.condition, args.epochs, args.episodes_per_epoch)))
        return

    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    jobs = [(s, k, "healthy") for k in args.kernels for s in args.seeds]
    jobs += [(s, "native", c) for c in args.controls for s in args.seeds]
    console = Console(stderr=True)
    with Progress(console=console) as progress, ThreadPoolExecutor(args.jobs) as pool:
        task = progress.add_task("training runs", total=len(jobs))
        futures = [pool.submit(launch, *job, args) for job in jobs]
        results = []
        for future in futures:
            results.append(future.result())
            progress.advance(task)
    table = Table(title=f"Go SR after each epoch ({args.episodes_per_epoch} episodes per epoch)")
    for column in ("condition", "kernel", "capability", "seed", "SR per epoch", "seconds"):
        table.add_column(column)
    for r in results:
        table.add_row(r["condition"], r["kernel"], r["cpu_capability"], str(r["seed"]),
                      " ".join(f"{v:.2f}" for v in r["sr_go"]), f"{r['seconds']:.0f}")
    Console().print(table)
    summary = summarise(results, args.group)
    Console().print(summary)
    from imagine_phys.experiments.machine import cpu_model  # here: the kernels are pinned before imports

    cpu = cpu_model()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "command": " ".join(["python", "scripts/learning_margin.py", *sys.argv[1:]]), "cpu": cpu,
        "epochs": args.epochs, "episodes_per_epoch": args.episodes_per_epoch, "kernel_sets": KERNEL_SETS,
        "runs": results, "summary": summary,
    }, indent=1))


if __name__ == "__main__":
    main()
