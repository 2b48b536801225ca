"""Time one HER-DDPG actor+critic update (fp32 vs bf16 autocast, 1 and 2 threads) and check bf16 accuracy.

Prints a table and writes ``docs/results/bench_update.json``. Rows:

* ``update`` — ``ddpg_update`` alone on a fixed batch (batch 256, and 1536 = the original's 6 workers × 256 with
  summed gradients, i.e. one Adam step on 1536 transitions);
* ``full`` — replay sample + HER relabelling with the learned MAR reward (50 candidates per 256 transitions, one
  all-pairs call on each group's relabelled half, one paired call on the kept rows) + update: the real per-update
  cost of the training loop.

Per-epoch estimates: the original does 6 × 50 updates of 256 per 12 episodes = 15,000 per epoch; the equivalent
single-process schedule is 2,500 updates of 1536 (same transitions, same Adam step count and Polyak cadence).
Accuracy: gradient cosine and Q error of bf16 vs fp32 at the same weights, then 300 updates from the same init on
the same stream of batches, comparing losses and Q predictions on held-out states against an fp32 control run on
inputs perturbed at bf16's rounding level (training is chaotic: that is the drift any perturbation causes).
Timings on a 2-vCPU machine shared with other processes are noisy; run it on an idle machine, read the medians.
"""

from __future__ import annotations

import json
import logging
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from imagine_phys.agent.ddpg import Batch, DDPGConfig, critic_target, ddpg_update, make_learner, update_targets
from imagine_phys.agent.her import HERConfig, LearnedRewardScorer, relabel
from imagine_phys.agent.replay import EpisodeReplay, ReplayConfig
from imagine_phys.cli.flags import parse_config
from imagine_phys.precision import bf16_support

logger = logging.getLogger("bench_update")


@dataclass(frozen=True)
class BenchConfig:
    """What to time."""

    batch_sizes: tuple[int, ...] = (256, 1536)
    """Update batch sizes."""
    threads: tuple[int, ...] = (1, 2)
    """torch intra-op thread counts."""
    warmup: int = 10
    """Untimed updates before timing."""
    repeats: int = 60
    """Timed updates per row (median reported)."""
    full_path: bool = True
    """Also time sample + relabel (learned MAR reward) + update."""
    accuracy_updates: int = 300
    """Updates of the fp32-vs-bf16 training comparison."""
    out: Path = Path("docs/results/bench_update.json")
    """Where to write the JSON results."""
    seed: int = 0
    """Seed of data and weights."""
    timing: bool = True
    """Run the timing rows (off: accuracy only)."""


def synthetic_batch(n: int, seed: int) -> Batch:
    """A batch at roughly the scale of real observations, rewards 0 / −1."""
    g = torch.Generator().manual_seed(seed)
    obs = 0.3 * torch.randn(n, 240, generator=g)
    return Batch(
        obs=obs,
        goal_emb=torch.tanh(torch.randn(n, 100, generator=g)),
        action=torch.rand(n, 3, generator=g) * 2 - 1,
        reward=(torch.rand(n, generator=g) < 0.5).float() - 1.0,
        next_obs=obs + 0.05 * torch.randn(n, 240, generator=g),
    )


def _median_ms(fn, warmup: int, repeats: int) -> tuple[float, float]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    times.sort()
    return 1e3 * statistics.median(times), 1e3 * times[len(times) // 10]


def time_update(batch_size: int, bf16: bool, cfg: BenchConfig) -> tuple[float, float]:
    config = DDPGConfig(bf16=bf16)
    learner = make_learner(config, seed=cfg.seed)
    batch = synthetic_batch(batch_size, cfg.seed)
    return _median_ms(lambda: ddpg_update(learner, batch, config), cfg.warmup, cfg.repeats)


def make_full_path(batch_size: int, bf16: bool, seed: int):
    """A closure doing one sample → relabel (learned MAR) → update, on a replay of random episodes."""
    from imagine_phys.reward.models import RewardModel, RewardModelConfig  # the reward module owns the model

    goals = [f"Grasp {c} {n}" for c in ("red", "blue", "green") for n in ("cat", "dog", "tree", "cow", "sofa")]
    goals += ["Go top", "Go left", "Go bottom right", "Grow any animal", "Grow red cat"]
    rng = np.random.default_rng(seed)
    replay = EpisodeReplay(ReplayConfig(capacity_episodes=2000))
    obs = (0.3 * rng.standard_normal((2000, 51, 240))).astype(np.float32)
    actions = rng.uniform(-1, 1, (2000, 50, 3)).astype(np.float32)
    replay.add_episodes(obs, actions, [list(rng.choice(goals, size=4, replace=False)) for _ in range(2000)])
    model = RewardModel(RewardModelConfig(seed=seed))
    scorer = LearnedRewardScorer(model.prob_all, model.prob, bf16=bf16)
    config = DDPGConfig(bf16=bf16)
    learner = make_learner(config, seed=seed)

    def step() -> None:
        sample = replay.sample(batch_size, rng)
        batch, _ = relabel(
            sample, replay.goal_names, scorer=scorer, embed=model.encode, known=goals, rng=rng, config=HERConfig()
        )
        ddpg_update(learner, batch, config)

    return step


def _cosine(a: list[torch.Tensor], b: list[torch.Tensor]) -> float:
    va, vb = torch.cat([x.flatten() for x in a]), torch.cat([x.flatten() for x in b])
    return float(torch.nn.functional.cosine_similarity(va, vb, dim=0))


def _gradients(learner, batch: Batch, config: DDPGConfig) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """Critic and actor gradients of one update's losses (no step)."""
    ctx = torch.autocast("cpu", dtype=torch.bfloat16) if config.bf16 else torch.autocast("cpu", enabled=False)
    y = critic_target(learner, batch, config)
    with ctx:
        q = learner.critic(batch.obs, batch.goal_emb, batch.action).float()
        pi = learner.actor(batch.obs, batch.goal_emb)
        pi_q = learner.critic(batch.obs, batch.goal_emb, pi).float()
    critic_params, actor_params = list(learner.critic.parameters()), list(learner.actor.parameters())
    g_c = torch.autograd.grad(((q - y) ** 2).mean(), critic_params)
    g_a = torch.autograd.grad(-pi_q.mean() + (pi.float() ** 2).mean(), actor_params)
    return list(g_c), list(g_a)


def accuracy(cfg: BenchConfig) -> dict[str, float]:
    """bf16 vs fp32: same-weights gradient agreement, then the drift of a 300-update training run."""
    fp32, bf16 = DDPGConfig(), DDPGConfig(bf16=True)
    a, b = make_learner(fp32, seed=cfg.seed), make_learner(bf16, seed=cfg.seed)
    probe = synthetic_batch(256, cfg.seed + 1)
    gc_a, ga_a = _gradients(a, probe, fp32)
    gc_b, ga_b = _gradients(b, probe, bf16)
    with torch.no_grad():
        q_a = a.critic(probe.obs, probe.goal_emb, probe.action)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            q_b = b.critic(probe.obs, probe.goal_emb, probe.action).float()
    result = {
        "critic_grad_cosine": _cosine(gc_a, gc_b),
        "actor_grad_cosine": _cosine(ga_a, ga_b),
        "q_rel_error_at_init": float((q_a - q_b).norm() / q_a.norm()),
    }
    # Training drift. Control: an fp32 run on inputs perturbed at bf16's rounding level (relative 2⁻⁸), which shows
    # how far two runs drift apart from a perturbation of that size alone (training is chaotic).
    c = make_learner(fp32, seed=cfg.seed)
    g = torch.Generator().manual_seed(cfg.seed + 3)
    batches = [synthetic_batch(256, 1000 + k) for k in range(16)]
    perturbed = [b._replace(obs=b.obs * (1 + 2**-8 * torch.randn(b.obs.shape, generator=g))) for b in batches]
    losses = {"fp32": [], "bf16": [], "control": []}
    for k in range(cfg.accuracy_updates):
        j = k % len(batches)
        losses["fp32"].append(ddpg_update(a, batches[j], fp32).critic_loss.item())
        losses["bf16"].append(ddpg_update(b, batches[j], bf16).critic_loss.item())
        losses["control"].append(ddpg_update(c, perturbed[j], fp32).critic_loss.item())
        if (k + 1) % 50 == 0:
            for learner, config in ((a, fp32), (b, bf16), (c, fp32)):
                update_targets(learner, config)
    held_out = synthetic_batch(1024, cfg.seed + 2)
    with torch.no_grad():
        nets = {"a": a, "b": b, "c": c}
        q = {name: m.critic(held_out.obs, held_out.goal_emb, held_out.action) for name, m in nets.items()}
        pi = {name: m.actor(held_out.obs, held_out.goal_emb) for name, m in nets.items()}
    result |= {
        "critic_loss_first": float(losses["fp32"][0]),
        "critic_loss_fp32_last50": float(np.mean(losses["fp32"][-50:])),
        "critic_loss_bf16_last50": float(np.mean(losses["bf16"][-50:])),
        "critic_loss_control_last50": float(np.mean(losses["control"][-50:])),
        "q_rel_diff_bf16_vs_fp32": float((q["a"] - q["b"]).norm() / q["a"].norm()),
        "q_rel_diff_control_vs_fp32": float((q["a"] - q["c"]).norm() / q["a"].norm()),
        "action_abs_diff_bf16_vs_fp32": float((pi["a"] - pi["b"]).abs().mean()),
        "action_abs_diff_control_vs_fp32": float((pi["a"] - pi["c"]).abs().mean()),
    }
    return result


def main(cfg: BenchConfig) -> dict:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rows = []
    precisions = (False, True) if bf16_support("cpu").native else (False,)
    if len(precisions) == 1:
        logger.info("bf16 timings skipped: this CPU has no native bf16 matmul (the accuracy check still runs)")
    for threads in cfg.threads if cfg.timing else ():
        torch.set_num_threads(threads)
        for batch_size in cfg.batch_sizes:
            for bf16 in precisions:
                median, p10 = time_update(batch_size, bf16, cfg)
                rows.append(
                    {
                        "what": "update",
                        "threads": threads,
                        "batch": batch_size,
                        "bf16": bf16,
                        "median_ms": median,
                        "p10_ms": p10,
                    }
                )
                if cfg.full_path:
                    median, p10 = _median_ms(make_full_path(batch_size, bf16, cfg.seed), cfg.warmup, cfg.repeats)
                    rows.append(
                        {
                            "what": "full",
                            "threads": threads,
                            "batch": batch_size,
                            "bf16": bf16,
                            "median_ms": median,
                            "p10_ms": p10,
                        }
                    )
    for row in rows:
        per_epoch_updates = 15_000 * 256 / row["batch"]
        row["epoch_s"] = row["median_ms"] * per_epoch_updates / 1e3
    torch.set_num_threads(1)
    acc = accuracy(cfg) if cfg.accuracy_updates > 0 else {}  # --accuracy-updates 0: timings only

    header = f"{'what':6} {'thr':>3} {'batch':>5} {'prec':>5} {'median ms':>10} {'p10 ms':>8} {'epoch s':>8}"
    lines = [header, "-" * len(header)]
    for r in rows:
        prec = "bf16" if r["bf16"] else "fp32"
        lines.append(
            f"{r['what']:6} {r['threads']:>3} {r['batch']:>5} {prec:>5} {r['median_ms']:>10.2f} "
            f"{r['p10_ms']:>8.2f} {r['epoch_s']:>8.1f}"
        )
    lines.append("")
    lines += [f"{k:40} {v:.4g}" for k, v in acc.items()]
    print("\n".join(lines))  # a script: the table is its output

    load = Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() else []
    result = {
        "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()},
        "torch": torch.__version__,
        "loadavg_at_end": load,
        "epoch_s_note": "median_ms × (15,000 × 256 / batch) updates per epoch of 600 episodes",
        "rows": rows,
        "bf16_accuracy": acc,
    }
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    cfg.out.write_text(json.dumps(result, indent=2) + "\n")
    logger.info("wrote %s", cfg.out)
    return result


if __name__ == "__main__":
    main(parse_config(BenchConfig, description=__doc__))
