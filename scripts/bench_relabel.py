"""What the judgement cache saves in a real run: policy-update cycles timed from a run's checkpoint, with and without
the cache, from the same state (docs/agent.md, Judgement cache).

Sampling by goal draws the same transitions many times between two reward updates, so how much the cache saves
depends on the replay a run has built; this starts from a stored one. Each variant restarts from the checkpoint and
runs ``--cycles`` cycles of ``updates_per_cycle`` HER-DDPG updates (no collection, no reward update: the cache from
the start of a reward period), timed with cProfile. Timing a whole period (100 cycles) is slow at the paper's batch,
so the pairs of a whole period are also counted from the sampling alone (``simulate_period``), and
``--relabel-only 100`` times sampling and relabelling alone over a whole period with the cache (``relabel_only``, CPU
time, a few minutes)::

    python scripts/bench_relabel.py --run runs/sweeps/imagination_kinematic/cgh-s0 --cycles 100 --plain-cycles 20 \
        [--batch-size 1536] [--relabel-only 100]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rich.progress import Progress

from imagine_phys.agent.her import relabel
from imagine_phys.agent.judgement_cache import JudgementCache
from imagine_phys.training.runner import load_trainer


def measure(run: Path, cycles: int, batch_size: int | None, cache: bool, progress: Progress | None = None
            ) -> dict[str, Any]:
    """Seconds per cycle, the relabelling share, the reward calls made (pairs) and the critic losses (to compare
    variants update by update) for one variant."""
    trainer = load_trainer(run)
    try:
        loop = trainer.config.loop
        if batch_size is not None:
            trainer.config = replace(trainer.config, loop=replace(loop, batch_size=batch_size))
        replay = trainer.config.replay
        trainer.judgements = JudgementCache(replay.capacity_episodes, replay.steps) if cache else None
        calls = {"pairs": 0}
        scorer_all_pairs = trainer.scorer.all_pairs

        def counted(states: torch.Tensor, goals: Any, embeddings: torch.Tensor) -> torch.Tensor:
            calls["pairs"] += states.shape[0] * len(goals)
            return scorer_all_pairs(states, goals, embeddings)

        object.__setattr__(trainer.scorer, "all_pairs", counted)  # the scorer is a frozen dataclass
        by_name = getattr(trainer.scorer, "by_name", None)
        if by_name is not None:  # the cache's calls by goal name (GoalJudge)

            def counted_by_name(states: torch.Tensor, goals: Any) -> torch.Tensor:
                calls["pairs"] += states.shape[0] * len(goals)
                return by_name(states, goals)

            object.__setattr__(trainer.scorer, "by_name", counted_by_name)
        profiler = cProfile.Profile()
        start = time.perf_counter()
        profiler.enable()
        task = progress.add_task("cache" if cache else "no cache", total=cycles) if progress else None
        # A reward period starts here (the cache is empty) and its clock runs as in training, one cycle's episodes
        # per cycle, so the cache's expected asks count down to the period's end; nothing is collected.
        trainer.last_reward_update = trainer.episodes
        for _ in range(cycles):
            trainer.update_policy()
            trainer.episodes += loop.episodes_per_cycle
            if progress is not None and task is not None:
                progress.advance(task)
        profiler.disable()
        seconds = time.perf_counter() - start
        stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]
        relabel = sum(cumulative for (_, _, name), (_, _, _, cumulative, _) in stats.items() if name == "relabel")
        return {
            "cache": cache, "seconds_per_cycle": seconds / cycles, "relabel_seconds_per_cycle": relabel / cycles,
            "relabel_share": relabel / seconds, "reward_pairs_per_cycle": calls["pairs"] / cycles,
            "critic_loss_mean": float(np.mean(trainer.stats.critic_loss)),
            "critic_losses": list(trainer.stats.critic_loss),
            "her_positive_mean": float(np.mean(trainer.stats.her_positive)),
            "batch_size": trainer.config.loop.batch_size, "episodes_stored": len(trainer.replay),
            "goals": len(trainer.goals.known) + len(trainer.goals.imagined),
        }
    finally:
        trainer.close()


def relabel_only(run: Path, cycles: int, batch_size: int | None, progress: Progress | None = None
                 ) -> dict[str, Any]:
    """CPU seconds per cycle of sampling and relabelling alone (no DDPG update), with the cache, over ``cycles``
    cycles from the start of a reward period: a whole period in a few minutes, without cProfile's overhead. The
    DDPG part of a cycle does not depend on the cache, so the timed variants give it."""
    trainer = load_trainer(run)
    try:
        loop = trainer.config.loop
        if batch_size is not None:
            trainer.config = replace(trainer.config, loop=replace(loop, batch_size=batch_size))
        replay, batch = trainer.config.replay, trainer.config.loop.batch_size
        trainer.judgements = cache = JudgementCache(replay.capacity_episodes, replay.steps)
        trainer.last_reward_update = trainer.episodes
        imagined = trainer.goals.imagined if trainer.goals.imagination_active(trainer.episodes) else ()
        seconds, positives = [], []
        task = progress.add_task("relabel only", total=cycles) if progress else None
        for _ in range(cycles):
            start = time.process_time()
            per_update, asks_left = trainer._relabel_asks_per_update(), trainer._relabel_asks_left()
            for update in range(loop.updates_per_cycle):
                sample = trainer.replay.sample(batch, trainer.rng)
                expected = trainer.expected_asks(sample.episode_ids, asks_left - update * per_update)
                _, info = relabel(sample, trainer.replay.goal_names, scorer=trainer.scorer, embed=trainer.embed,
                                  known=trainer.goals.known, imagined=imagined, rng=trainer.rng,
                                  config=trainer.config.her, cache=cache, expected_asks=expected)
                positives.append(float(info.positive.mean()))
            trainer.episodes += loop.episodes_per_cycle
            seconds.append(time.process_time() - start)
            if progress is not None and task is not None:
                progress.advance(task)
        quarter = max(1, cycles // 4)
        return {"cycles": cycles, "batch_size": batch, "cpu_seconds_per_cycle": float(np.mean(seconds)),
                "first_quarter_cpu_seconds_per_cycle": float(np.mean(seconds[:quarter])),
                "rest_cpu_seconds_per_cycle": float(np.mean(seconds[quarter:] or seconds)),
                "her_positive_mean": float(np.mean(positives)), "judged_pairs": cache.judged_pairs,
                "looked_up_pairs": cache.looked_up_pairs}
    finally:
        trainer.close()


def simulate_period(run: Path, batch_size: int | None, seed: int = 0) -> dict[str, Any]:
    """Reward pairs over one whole reward period with and without the cache, from the sampling alone (no reward
    calls, so cheap): the replay's index is sampled as ``update_policy`` does, and a transition costs 50 pairs per
    sample without the cache; with it, the goals' count once for a transition whose expected samples to the end of
    the period cost at least that at its first sample, and otherwise 50 per sample until it has cost the goals'
    count, then that count once (the break-even rule). The break-even rule alone, the earlier rule (every goal at the
    second sample) and each row's cheaper choice in hindsight are counted too, for comparison."""
    trainer = load_trainer(run)
    try:
        loop = trainer.config.loop
        batch = batch_size or loop.batch_size
        period_cycles = loop.reward_update_every // loop.episodes_per_cycle
        samples = period_cycles * loop.updates_per_cycle * batch
        flat, start, count, nonempty = trainer.replay._index()
        rng = np.random.default_rng(seed)
        goal_ids = nonempty[rng.integers(0, nonempty.size, size=samples)]
        slots = flat[start[goal_ids] + rng.integers(0, count[goal_ids])]
        steps = trainer.config.replay.steps
        keys = slots.astype(np.int64) * (steps + 1) + rng.integers(0, steps, size=samples)
        unique, first, touches = np.unique(keys, return_index=True, return_counts=True)
        goals = len(trainer.goals.known) + len(trainer.goals.imagined)
        candidates = trainer.config.her.n_candidates
        plain = samples * candidates
        rents = -(-goals // candidates)  # samples judged on the candidates before a row has cost `goals` pairs
        break_even = np.where(touches <= rents, touches * candidates, rents * candidates + goals)
        # the trainer's rule: at a row's first sample, buy if its expected samples to the period's end cost that much
        share = trainer.replay.draw_probabilities(unique // (steps + 1)) / steps
        bought = (1.0 + share * (samples - first - 1)) * candidates >= goals
        cached = int(np.where(bought, goals, break_even).sum())
        second = int(touches[touches == 1].sum() * candidates + (touches >= 2).sum() * (candidates + goals))
        best = int(np.minimum(touches * candidates, goals).sum())  # each row's cheaper choice, known in hindsight
        return {"batch_size": batch, "period_cycles": period_cycles, "samples": samples,
                "distinct_transitions": int(touches.size), "goals": goals, "pairs_without_cache": plain,
                "pairs_with_cache": cached, "pairs_ratio": cached / plain,
                "pairs_ratio_break_even_only": int(break_even.sum()) / plain,
                "pairs_ratio_fill_on_second_sample": second / plain, "pairs_ratio_hindsight_best": best / plain}
    finally:
        trainer.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="a run directory with a checkpoint")
    parser.add_argument("--cycles", type=int, default=25,
                        help="cycles timed with the cache (100 = one study reward period); 0: only count the pairs "
                             "of a period from the sampling")
    parser.add_argument("--plain-cycles", type=int, default=None,
                        help="cycles timed without the cache (default --cycles; its cost per cycle is steady)")
    parser.add_argument("--batch-size", type=int, default=None, help="override the run's (paper: 1536)")
    parser.add_argument("--relabel-only", type=int, default=0, metavar="CYCLES",
                        help="also time sampling and relabelling alone, with the cache, over CYCLES cycles from the "
                             "start of a reward period (CPU time; 100 = a study or paper period)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("docs/results/bench_relabel.json"))
    args = parser.parse_args()
    if not (args.run / "checkpoint.pt").is_file():
        parser.exit(2, f"bench_relabel.py: {args.run} has no checkpoint.pt: pass a run directory that has trained "
                       f"at least one epoch\n")
    torch.set_num_threads(args.threads)
    period = simulate_period(args.run, args.batch_size)
    print(f"one reward period ({period['period_cycles']} cycles, batch {period['batch_size']}): "
          f"{period['samples']:,} samples of {period['distinct_transitions']:,} distinct transitions; reward pairs "
          f"with the cache / without: {period['pairs_ratio']:.2f} (break-even only: "
          f"{period['pairs_ratio_break_even_only']:.2f}; filling every row at its second sample: "
          f"{period['pairs_ratio_fill_on_second_sample']:.2f}; the best choice per row in hindsight: "
          f"{period['pairs_ratio_hindsight_best']:.2f})")
    result: dict[str, Any] = {"run": str(args.run), "threads": args.threads, "full_reward_period_from_sampling": period}
    if args.relabel_only > 0:
        with Progress() as progress:
            alone = relabel_only(args.run, args.relabel_only, args.batch_size, progress)
        result["relabel_only_with_cache"] = alone
        print(f"sampling + relabelling alone with the cache, {alone['cycles']} cycles from a period's start: "
              f"{alone['cpu_seconds_per_cycle']:.2f} CPU s per cycle (first quarter "
              f"{alone['first_quarter_cpu_seconds_per_cycle']:.2f}, "
              f"the rest {alone['rest_cpu_seconds_per_cycle']:.2f})")
    if args.cycles > 0:
        plain_cycles = args.plain_cycles or args.cycles
        with Progress() as progress:
            plain = measure(args.run, plain_cycles, args.batch_size, False, progress)
            cached = measure(args.run, args.cycles, args.batch_size, True, progress)
        shared = min(len(plain["critic_losses"]), len(cached["critic_losses"]))
        same = plain.pop("critic_losses")[:shared] == cached.pop("critic_losses")[:shared]
        result.update({"cycles": args.cycles, "plain_cycles": plain_cycles, "variants": [plain, cached],
                       "speedup_per_cycle": plain["seconds_per_cycle"] / cached["seconds_per_cycle"],
                       "same_losses": same})
        print(f"{args.run}: {plain['episodes_stored']} episodes stored, {plain['goals']} goals, batch "
              f"{plain['batch_size']}, {args.cycles} cycles of updates with the cache, {plain_cycles} without")
        print(f"{'':<10}{'s/cycle':>10}{'relabel s':>11}{'share':>8}{'reward pairs/cycle':>20}")
        for row in (plain, cached):
            print(f"{'cache' if row['cache'] else 'no cache':<10}{row['seconds_per_cycle']:>10.2f}"
                  f"{row['relabel_seconds_per_cycle']:>11.2f}{row['relabel_share']:>8.1%}"
                  f"{row['reward_pairs_per_cycle']:>20,.0f}")
        print(f"speed-up per cycle {result['speedup_per_cycle']:.2f}x; the same critic losses update by update: "
              f"{same}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
