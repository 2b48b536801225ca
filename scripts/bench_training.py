"""Throughput of the full IMAGINE agent: episodes/hour, updates/s and where the time goes (profile).

Runs the real training loop on a preset (``paper`` by default: learned reward, CGH, MA policy, 50 updates of
6 × 256 per 12 episodes, every HER row relabelled) for a few warm-up cycles, then times ``--cycles`` cycles with
cProfile, and extrapolates one epoch (paper: 600 episodes, 2,500 updates of batch 1,536 = the original's 15,000
updates of batch 256). It prints the share of a cycle spent relabelling, and the machine's fp32 matmul rate next to
the update rate, so a reader sees how far from the floor it is::

    python scripts/bench_training.py --cycles 4 [--preset study] [--bf16] [--threads 2]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import time
from dataclasses import replace
from pathlib import Path

import torch

from imagine_phys.precision import bf16_support, matmul_gflops
from imagine_phys.training.config import PRESETS
from imagine_phys.training.loop import Trainer

FUNCTIONS = ("relabel", "ddpg_update", "sample", "collect_cycle", "maybe_update_reward", "all_pairs", "act")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=4)
    parser.add_argument("--warmup-cycles", type=int, default=10)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--bf16", action="store_true")
    parser.add_argument("--env", default="kinematic")
    parser.add_argument("--preset", default="paper", choices=sorted(PRESETS))
    parser.add_argument("--out", type=Path, default=Path("docs/results/bench_training.json"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.bf16 and not (support := bf16_support("cpu")).native:
        parser.exit(2, f"bench_training.py {support.refusal()}\n")
    # Updates from the first timed cycle on (the schedule's wait for the first reward update is not what is timed).
    config = PRESETS[args.preset].with_overrides(backend=args.env, eval_episodes_per_goal=0, imagination_from_epoch=0,
                                                 policy_updates_wait_for_reward=False)
    config = replace(config, ddpg=replace(config.ddpg, bf16=args.bf16))
    trainer = Trainer(config)
    for _ in range(args.warmup_cycles):  # fill the replay and the goal memory; no updates yet
        trainer.collect_cycle()
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.enable()
    for _ in range(args.cycles):
        trainer.collect_cycle()
        trainer.update_policy()
    profiler.disable()
    seconds = time.perf_counter() - start
    stats = pstats.Stats(profiler)
    where = {}
    for (_, _, name), (_, _, _, cumulative, _) in stats.stats.items():  # type: ignore[attr-defined]
        if name in FUNCTIONS:
            where[name] = where.get(name, 0.0) + cumulative
    loop = config.loop
    per_cycle = seconds / args.cycles
    epoch_seconds = per_cycle * loop.cycles_per_epoch
    updates = args.cycles * loop.updates_per_cycle
    result = {
        "preset": args.preset, "env": args.env, "threads": args.threads, "bf16": args.bf16, "cycles": args.cycles,
        "batch_size": loop.batch_size, "updates_per_cycle": loop.updates_per_cycle,
        "seconds_per_cycle": per_cycle, "updates_per_s": updates / seconds,
        "batch256_updates_per_s": updates * loop.batch_size / 256 / seconds,
        "episodes_per_hour": args.cycles * loop.episodes_per_cycle / seconds * 3600,
        "epoch_minutes_extrapolated": epoch_seconds / 60,
        "seconds_in": {k: v / args.cycles for k, v in sorted(where.items())},
        "relabel_share_of_cycle": where.get("relabel", 0.0) / seconds,
        "relabel_every_row": config.her.relabel_every_row,
        "imagined_goals": len(trainer.goals.imagined), "known_goals": len(trainer.goals.known),
        "load_average": os.getloadavg(),
        # How far the update is from the machine's floor: the fp32 matmul rate at this thread count, 1024³.
        "fp32_matmul_gflops": matmul_gflops(torch.float32, threads=args.threads, size=1024),
    }
    trainer.close()
    print(f"{'measure':<34}{'value':>12}")
    for key in ("seconds_per_cycle", "updates_per_s", "batch256_updates_per_s", "episodes_per_hour",
                "epoch_minutes_extrapolated"):
        print(f"{key:<34}{result[key]:>12.2f}")
    for key, value in result["seconds_in"].items():
        print(f"  s/cycle in {key:<22}{value:>12.3f}")
    print(f"{'relabelling, share of a cycle':<34}{result['relabel_share_of_cycle']:>12.1%}")
    print(f"{'fp32 matmul GFLOP/s (1024³)':<34}{result['fp32_matmul_gflops']:>12.1f}")
    print(f"load average {result['load_average']}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
