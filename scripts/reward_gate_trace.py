"""How MAR's training goes on the Go goals, epoch by epoch, with either OR net (docs/results/physics_reward.md).

Go goals depend on the agent's position only, which every object's sub-state carries in its first two features. For
each run this records, at chosen epochs: the attention gates of those two features averaged over the Go goals, the
mean gate, MAR's mean probability on Go positives and negatives, the Go goals' macro-F1 and the validation F1 on every
train goal, on the training protocol of ``scripts/reward_mechanism.py`` (dataset seed 0, model seed = split seed)::

    python scripts/reward_gate_trace.py --backend physics --seeds 0,1 --or-net soft,sharp --epochs 20
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from grammar.split import make_split
from imagine_phys.experiments.machine import cpu_model
from imagine_phys.reward import table
from imagine_phys.reward.dataset import DatasetConfig, load_or_build
from imagine_phys.reward.memory import RewardMemory
from imagine_phys.reward.metrics import per_goal_f1
from imagine_phys.reward.models import RewardArchitecture, RewardModel, RewardModelConfig
from imagine_phys.reward.or_net import OR_NET_RECIPES, OrNetRecipe
from imagine_phys.reward.trainer import RewardTrainConfig, RewardTrainer

TRACE_EPOCHS = (0, 1, 2, 3, 5, 8, 12, 20, 30, 40)
PROBE_STATES = 5000  # training states the Go probe reads


def trace(backend: str, seed: int, or_net: OrNetRecipe, epochs: int, trajectories: int) -> dict[str, Any]:
    """One MAR run for ``epochs`` × 200 batches, with the Go-goal probe at :data:`TRACE_EPOCHS`."""
    data = load_or_build(DatasetConfig(trajectories=trajectories, backend=backend, seed=0))[0]
    episodes = table.split_episodes(data, 0.2, np.random.default_rng(seed)).train
    memory = RewardMemory(capacity=len(episodes))
    memory.add(data.final_states(episodes), [data.said(int(e), "train") for e in episodes])
    train_goals = make_split().train
    known = [g for g, n in zip(train_goals, memory.labels(train_goals).sum(axis=0), strict=True) if n > 0]
    go = [g for g in known if g.startswith("Go ")]
    probe_rows = np.arange(min(PROBE_STATES, len(memory)))
    states = torch.from_numpy(memory.states[probe_rows])
    labels = memory.labels(go, probe_rows).astype(bool)
    model = RewardModel(RewardModelConfig(architecture=RewardArchitecture.MAR, seed=seed, or_net=or_net))
    config = RewardTrainConfig(max_epochs=epochs, batches_per_epoch=200, patience=epochs, val_recent=len(memory),
                               val_fraction=0.05, seed=seed)
    rows: list[dict[str, Any]] = []

    def probe(epoch: int, val_f1: float, m: RewardModel) -> None:
        if epoch not in TRACE_EPOCHS:
            return
        with torch.no_grad():
            h = m.encoder(m.tokenizer.encode(go, m.config.unknown, device=m.device))
            gates = torch.sigmoid(m.head.attention(h))  # (Go goals, 84)
            prob = m.prob_all(states, h).numpy()  # fresh embeddings: the encoder trains between calls
        rows.append({
            "epoch": epoch, "val_f1": round(float(val_f1), 4),
            "gate_x": round(float(gates[:, 0].mean()), 4), "gate_y": round(float(gates[:, 1].mean()), 4),
            "gate_mean": round(float(gates.mean()), 4),
            "prob_go_positive": round(float(prob[labels].mean()), 4),
            "prob_go_negative": round(float(prob[~labels].mean()), 4),
            "go_f1": round(float(np.nanmean(per_goal_f1(prob > 0.5, labels))), 4),
        })

    start = time.perf_counter()
    result = RewardTrainer(model, config).fit(memory, known, on_epoch_end=probe)
    return {"backend": backend, "seed": seed, "or_net": or_net, "epochs": epochs, "trace": rows,
            "best_val_f1": result.best_score, "best_epoch": result.best_epoch,
            "go_f1_at_best": {g: round(result.per_goal_f1[g], 3) for g in go},
            "seconds": round(time.perf_counter() - start, 1)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=("kinematic", "physics"), default="physics")
    parser.add_argument("--seeds", default="0,1", help="comma-separated")
    parser.add_argument("--or-net", default="soft,sharp", help=f"comma-separated, of {sorted(OR_NET_RECIPES)}")
    parser.add_argument("--epochs", type=int, default=20)
    parser.add_argument("--trajectories", type=int, default=50_000)
    parser.add_argument("--out", type=Path, default=Path("docs/results/physics_reward/gate_trace.json"))
    args = parser.parse_args(argv)
    recipes = args.or_net.split(",")
    unknown = sorted(set(recipes) - set(OR_NET_RECIPES))
    if unknown:
        parser.error(f"unknown OR net recipe(s) {unknown}; known: {sorted(OR_NET_RECIPES)}")
    torch.set_num_threads(1)
    runs = []
    for seed in (int(s) for s in args.seeds.split(",")):
        for recipe in recipes:
            run = trace(args.backend, seed, recipe, args.epochs, args.trajectories)  # type: ignore[arg-type]
            runs.append(run)
            print(f"{args.backend} seed {seed} OR {recipe}: best val F1 {run['best_val_f1']:.3f}", file=sys.stderr)
            print(f"  {'epoch':>5} {'val F1':>7} {'gate x':>7} {'gate y':>7} {'gates':>6} {'p(Go+)':>7} "
                  f"{'p(Go-)':>7} {'Go F1':>6}", file=sys.stderr)
            for r in run["trace"]:
                print(f"  {r['epoch']:>5} {r['val_f1']:>7.3f} {r['gate_x']:>7.3f} {r['gate_y']:>7.3f} "
                      f"{r['gate_mean']:>6.3f} {r['prob_go_positive']:>7.3f} {r['prob_go_negative']:>7.3f} "
                      f"{r['go_f1']:>6.3f}", file=sys.stderr)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"command": "python scripts/reward_gate_trace.py " + " ".join(argv or sys.argv[1:]),
                                    "machine": cpu_model(), "runs": runs},
                                   indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
