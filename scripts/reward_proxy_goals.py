"""Can training data alone tell which fit of MAR generalises? Hold out proxy goals and see if they predict test F1.

Fits of MAR that reach the same validation F1 on the train goals differ widely on test goals
(docs/results/physics_reward.md), so validation F1 cannot choose among fits. Test goals pair a word with a predicate
it was never heard with. This script holds out train goals built the same way, so that a word is heard with one
predicate only:

- ``Grasp {red,blue,green,any} cat``: "cat" is then heard only with Grow (like type 4, ``Grasp fly``);
- ``Grasp {red,blue,green,any} plant``: the category "plant" only with Grow (like type 3, ``Grasp animal``);
- ``Grow {red,blue,any} dog``: "dog" only with Grasp (like type 5, ``Grow`` + a plant; ``Grow green dog`` is a
  test goal already).

Each word stays heard in some train goal (holding out both ``Grasp cat`` and ``Grow cat`` would make "cat" a word
never heard, like type 2).

These are trained on neither as positives nor as negatives. Each fit is then scored on the proxy goals, using the
social partner's descriptions of held-out final states, which are data a co-training run has too. It is also scored
on test goals (oracle labels at random steps, as in the reward table). If proxy F1 ranks fits as test F1 does, a
restart could be chosen by it.

    python scripts/reward_proxy_goals.py --backend physics --seeds 0,1,2,3,4,5,6,7,8,9 \
        --out docs/results/physics_reward/proxy_goals_physics.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy import stats

from grammar.split import TYPE_NAMES, make_split
from imagine_phys.experiments.machine import cpu_model
from imagine_phys.reward import table
from imagine_phys.reward.dataset import DatasetConfig, load_or_build
from imagine_phys.reward.metrics import per_goal_f1
from imagine_phys.reward.models import RewardArchitecture, RewardModel, RewardModelConfig
from imagine_phys.reward.trainer import RewardTrainConfig, RewardTrainer

COLOURS = ("red", "blue", "green", "any")
PROXY_GOALS = (tuple(f"Grasp {c} {word}" for word in ("cat", "plant") for c in COLOURS)
               + tuple(f"Grow {c} dog" for c in ("red", "blue", "any")))


def macro(values: np.ndarray) -> float:
    """Mean of the defined values (nan if none)."""
    defined = values[~np.isnan(values)]
    return float(defined.mean()) if defined.size else float("nan")


def run(backend: str, seed: int, epochs: int, trajectories: int, test_states: int) -> dict[str, Any]:
    """One fit with the proxy goals held out: its validation, proxy and test scores."""
    data = load_or_build(DatasetConfig(trajectories=trajectories, backend=backend, seed=0))[0]
    split = table.split_episodes(data, 0.2, np.random.default_rng(seed))
    memory = table.training_memory(data, split.train)
    goals = make_split()
    counts = memory.labels(goals.train).sum(axis=0)
    known = [g for g, n in zip(goals.train, counts, strict=True) if n > 0 and g not in PROXY_GOALS]
    model = RewardModel(RewardModelConfig(architecture=RewardArchitecture.MAR, seed=seed, or_net="sharp"))
    config = RewardTrainConfig(max_epochs=epochs, batches_per_epoch=200, patience=epochs, val_recent=len(memory),
                               val_fraction=0.05, seed=seed)
    start = time.perf_counter()
    result = RewardTrainer(model, config).fit(memory, known)
    seconds = time.perf_counter() - start

    # proxy goals on held-out final states, labelled by the social partner (what a co-training run also has)
    final = data.final_states(split.heldout)
    proxy = list(PROXY_GOALS)
    assert set(proxy) <= set(goals.train), "every proxy goal is a train goal"
    columns = [list(data.goals).index(g) for g in proxy]
    proxy_per_goal = per_goal_f1(table.predict(model, final, proxy), data.final_said[split.heldout][:, columns])

    states, labels = table.test_sample(data, split.heldout, test_states, np.random.default_rng(seed + 1))
    f1_train, f1_test, by_type, per_goal = table.f1_scores(table.predict(model, states, data.goals), labels,
                                                           data.goals)
    return {"seed": seed, "cpu": cpu_model(), "best_val_f1": result.best_score, "best_epoch": result.best_epoch,
            "train_seconds": round(seconds, 1),
            "proxy_f1": macro(proxy_per_goal),
            "proxy_f1_by_goal": dict(zip(proxy, proxy_per_goal.tolist(), strict=True)),
            "proxy_f1_test_states": macro(np.array([per_goal[g] for g in proxy], dtype=float)),
            "f1_train": f1_train, "f1_test": f1_test, "by_type": by_type}


def correlations(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Spearman's rho (and p) of proxy F1 against test F1 and types 3-5, over all fits."""
    proxy = [r["proxy_f1"] for r in runs]
    out: dict[str, Any] = {}
    for key, values in (("f1_test", [r["f1_test"] for r in runs]),
                        *((t, [r["by_type"][t] for r in runs]) for t in ("type3", "type4", "type5")),
                        ("best_val_f1", [r["best_val_f1"] for r in runs])):
        rho, p = stats.spearmanr(proxy, values)
        out[key] = {"rho": float(rho), "p": float(p)}
    return out


def selection(runs: list[dict[str, Any]], k: int) -> dict[str, float]:
    """Over every k of the fits (as if they were k restarts): the mean F1 test of the fit chosen by proxy F1, by
    validation F1, and of the best one (an oracle that sees test goals)."""
    test = np.array([r["f1_test"] for r in runs])
    proxy = np.array([r["proxy_f1"] for r in runs])
    val = np.array([r["best_val_f1"] for r in runs])
    picks = [list(c) for c in combinations(range(len(runs)), k)]
    return {"by_proxy": float(np.mean([test[c][np.argmax(proxy[c])] for c in picks])),
            "by_validation": float(np.mean([test[c][np.argmax(val[c])] for c in picks])),
            "oracle": float(np.mean([test[c].max() for c in picks])), "mean": float(test.mean())}


def write(args: argparse.Namespace, ordered: list[dict[str, Any]], argv: list[str] | None) -> None:
    """The JSON record: the budget, every fit, the correlations and the best-of-3 selection."""
    record = {"backend": args.backend, "epochs": args.epochs, "batches_per_epoch": 200,
              "trajectories": args.trajectories, "test_states": args.test_states, "or_net": "sharp",
              "proxy_goals": list(PROXY_GOALS), "threads": args.threads,
              "cpu": cpu_model(),
              "command": "python scripts/reward_proxy_goals.py " + " ".join(sys.argv[1:] if argv is None else argv),
              "runs": ordered, "spearman_proxy_vs": correlations(ordered) if len(ordered) > 2 else None,
              "best_of_3": selection(ordered, 3) if len(ordered) >= 3 else None}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backend", choices=("kinematic", "physics"), default="physics")
    parser.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated fit seeds (data split and weights)")
    parser.add_argument("--epochs", type=int, default=40, help="epochs of 200 batches (fixed: no early stop)")
    parser.add_argument("--trajectories", type=int, default=50_000, help="dataset size (built under data/)")
    parser.add_argument("--test-states", type=int, default=20_000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("docs/results/physics_reward/proxy_goals_physics.json"))
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    seeds = [int(s) for s in args.seeds.split(",")]
    stored = json.loads(args.out.read_text()) if args.out.exists() else {}
    same = stored.get("backend") == args.backend and stored.get("epochs") == args.epochs
    runs = {r["seed"]: r for r in stored.get("runs", [])} if same else {}
    for seed in seeds:
        if seed in runs:
            continue
        runs[seed] = run(args.backend, seed, args.epochs, args.trajectories, args.test_states)
        r = runs[seed]
        print(f"seed {seed}: val {r['best_val_f1']:.3f}  proxy {r['proxy_f1']:.2f}  F1 test {r['f1_test']:.2f}  "
              + "  ".join(f"{t} {r['by_type'][t]:.2f}" for t in TYPE_NAMES), flush=True)
        write(args, [runs[s] for s in sorted(runs)], argv)
    ordered = [runs[s] for s in sorted(runs)]
    write(args, ordered, argv)
    if len(ordered) > 2:
        for key, c in correlations(ordered).items():
            print(f"Spearman proxy F1 vs {key}: rho = {c['rho']:+.2f}, p = {c['p']:.3f}")
        best = selection(ordered, 3)
        print(f"best of 3 fits, mean F1 test: chosen by proxy F1 {best['by_proxy']:.2f}, by validation F1 "
              f"{best['by_validation']:.2f}, the best {best['oracle']:.2f} (all fits: {best['mean']:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
