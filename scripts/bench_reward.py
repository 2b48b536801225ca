"""Benchmark the learned reward function on CPU: the HER relabelling call (256 states × 50 goals), a training step,
the validation call and the embedding cache, in float32 and bfloat16 autocast, with 1 and 2 threads.

Also reports how far bf16 decisions stray from float32 on a briefly trained MAR (synthetic Go/Grasp data).
Prints a table and writes ``docs/results/bench_reward.json``.

    python scripts/bench_reward.py [--reps 50] [--out docs/results/bench_reward.json]
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.table import Table

from imagine_phys.cli.flags import parse_config
from imagine_phys.experiments.machine import cpu_model
from imagine_phys.precision import bf16_support
from imagine_phys.reward.fused import fused_bf16_available
from imagine_phys.reward.memory import GoalExamples, RewardMemory, build_batch
from imagine_phys.reward.models import RewardModel, RewardModelConfig
from imagine_phys.reward.synthetic import synthetic_states
from imagine_phys.reward.trainer import RewardTrainConfig, RewardTrainer, train_reward


@dataclass(frozen=True)
class BenchConfig:
    """What to measure."""

    reps: int = 60
    """Timed repetitions per case (after warm-up), split in 3 rounds."""
    states: int = 256
    """States per relabelling call."""
    goals: int = 50
    """Candidate goals per relabelling call."""
    threads: tuple[int, ...] = (1, 2)
    """torch thread counts to measure."""
    train_epochs: int = 5
    """Epochs (of 200 batches) of the short MAR training used for the bf16 agreement check."""
    out: Path = Path("docs/results/bench_reward.json")
    """Where the JSON results go."""


def timed(fn: Callable[[], object], reps: int, rounds: int = 3) -> dict[str, float]:
    """Wall time of ``fn`` in ms: the best of ``rounds`` round medians (bursts of load from other processes on
    these shared cores hit single rounds), plus the median and 90th percentile over all samples."""
    for _ in range(max(3, reps // 10)):
        fn()
    per_round = max(1, reps // rounds)
    medians, samples = [], []
    for _ in range(rounds):
        current = []
        for _ in range(per_round):
            start = time.perf_counter()
            fn()
            current.append((time.perf_counter() - start) * 1e3)
        medians.append(statistics.median(current))
        samples += current
    samples.sort()
    return {
        "best_round_median_ms": min(medians),
        "median_ms": statistics.median(samples),
        "p90_ms": samples[int(0.9 * (len(samples) - 1))],
    }


def cpu_flags() -> str:
    """The CPU model and whether it has AMX-BF16 (Linux only)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return cpu_model()
    return f"{cpu_model()}; amx_bf16={'amx_bf16' in text}"


def main(cfg: BenchConfig) -> None:
    console = Console(width=120)
    states, said = synthetic_states(6000, seed=0, grasp_prob=0.6)
    memory = RewardMemory()
    memory.add(states, said)
    known = sorted(memory.goals)
    rng = np.random.default_rng(0)
    candidates = [known[i] for i in rng.choice(len(known), size=cfg.goals, replace=False)]
    batch_states = torch.from_numpy(states[rng.choice(len(states), size=cfg.states, replace=False)])
    val_states = states[-240:]

    torch.set_num_threads(max(cfg.threads))
    mar = RewardModel(RewardModelConfig(seed=0))
    train_cfg = RewardTrainConfig(max_epochs=cfg.train_epochs, batches_per_epoch=200, patience=cfg.train_epochs)
    trained = train_reward(mar, memory, known, train_cfg)
    far = RewardModel(RewardModelConfig(architecture="far", seed=0))

    trainer = RewardTrainer(RewardModel(RewardModelConfig(seed=1)), RewardTrainConfig())
    order = memory.order()
    examples = GoalExamples.from_labels(memory.labels(known, order), order)
    onehot = trainer.model.tokenizer.encode(known)
    all_states = torch.from_numpy(memory.states)
    batch = build_batch(examples, rng)
    rows: list[dict[str, object]] = []
    precisions = (False, True) if bf16_support("cpu").native else (False,)
    if len(precisions) == 1:
        console.print("bf16 timings skipped: this CPU has no native bf16 matmul (the agreement check still runs)")
    for threads in cfg.threads:
        torch.set_num_threads(threads)
        for name, model in (("mar", mar), ("far", far)):
            for bf16 in precisions:
                t = timed(lambda m=model, b=bf16: m.judge_pairs(batch_states, candidates, bf16=b), cfg.reps)
                rows.append(
                    {
                        "case": f"{name} judge_pairs {cfg.states}x{cfg.goals}",
                        "dtype": "bf16" if bf16 else "fp32",
                        "threads": threads,
                        **t,
                    }
                )
        t = timed(lambda: mar.prob_pairs(val_states, known), max(5, cfg.reps // 5))
        rows.append(
            {"case": f"mar validation {len(val_states)}x{len(known)}", "dtype": "fp32", "threads": threads, **t}
        )
        t = timed(lambda: trainer.train_step(all_states, onehot, batch), max(5, cfg.reps // 2))
        rows.append({"case": f"mar train step 512 slots, {len(known)} goals", "dtype": "fp32", "threads": threads, **t})
        t = timed(lambda: build_batch(examples, rng), cfg.reps)
        rows.append({"case": "build_batch 512 slots", "dtype": "-", "threads": threads, **t})
        mar.encode(candidates)
        t = timed(lambda: mar.encode(candidates), cfg.reps)
        rows.append({"case": f"encode {cfg.goals} goals (cache hit)", "dtype": "fp32", "threads": threads, **t})

    # bf16 vs float32 decisions of the trained MAR on held-out states and every known goal.
    test_states, _ = synthetic_states(2000, seed=7, grasp_prob=0.6)
    p32 = mar.prob_pairs(test_states, known, bf16=False)
    p16 = mar.prob_pairs(test_states, known, bf16=True)
    agreement = {
        "pairs": int(p32.numel()),
        "max_abs_prob_diff": float((p32 - p16).abs().max()),
        "decision_disagreement": float(((p32 > 0.5) != (p16 > 0.5)).float().mean()),
        "trained_val_macro_f1": trained.best_score,
    }

    table = Table(title=f"reward function, torch {torch.__version__}, {cpu_flags()}")
    for column in ("case", "dtype", "threads", "best-round median ms", "median ms", "p90 ms"):
        table.add_column(column)
    for row in rows:
        table.add_row(
            str(row["case"]),
            str(row["dtype"]),
            str(row["threads"]),
            f"{row['best_round_median_ms']:.2f}",
            f"{row['median_ms']:.2f}",
            f"{row['p90_ms']:.2f}",
        )
    console.print(table)
    console.print(
        f"bf16 vs fp32 on {agreement['pairs']} pairs: max |Δp| {agreement['max_abs_prob_diff']:.4f}, "
        f"decisions differ on {100 * agreement['decision_disagreement']:.3f}% "
        f"(MAR val macro-F1 {agreement['trained_val_macro_f1']:.3f})"
    )
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    console.print(f"1-min load average at the end: {load:.2f} (other work on these cores distorts 2-thread timings)")
    result = {
        "config": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(cfg).items()},
        "machine": {
            "cpu": cpu_flags(),
            "torch": torch.__version__,
            "python": platform.python_version(),
            "load_average_1min": load,
            "fused_bf16_linear_relu": fused_bf16_available(),
        },
        "timings": rows,
        "bf16_agreement": agreement,
    }
    cfg.out.write_text(json.dumps(result, indent=2) + "\n")
    console.print(f"wrote {cfg.out}")


if __name__ == "__main__":
    main(parse_config(BenchConfig, description=__doc__))
