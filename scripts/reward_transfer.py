"""Where a learned reward's generalization comes from: train on one backend's states, test on either's.

The reward table protocol (``imagine_phys.reward.table``: final states of train-goal episodes with the train
descriptions, test states at any step of held-out episodes, macro-F1) at a short time budget, with the training and
the test states taken from different backends, and optional ablations applied to both (``positions``,
``held-centre``, ``gripper``: see ``imagine_phys.reward.ablations``).

    python scripts/reward_transfer.py --train physics --test kinematic
    python scripts/reward_transfer.py --train physics --test physics --ablation positions --seconds 90

Prints macro-F1 on G_train and G_test, per generalization type, and the test goals' precision and recall.
The datasets are the reward table's (built on first use and cached under ``data/``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from grammar.split import make_split
from imagine_phys.reward import table
from imagine_phys.reward.ablations import ABLATIONS, ablate
from imagine_phys.reward.dataset import DatasetConfig, TrajectoryDataset, load_or_build
from imagine_phys.reward.memory import RewardMemory
from imagine_phys.reward.models import RewardModel, RewardModelConfig
from imagine_phys.reward.trainer import RewardTrainConfig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", choices=("kinematic", "physics"), default="physics")
    parser.add_argument("--test", choices=("kinematic", "physics"), default="kinematic")
    parser.add_argument("--architecture", choices=("mar", "far"), default="mar")
    parser.add_argument("--ablation", choices=ABLATIONS, default="none")
    parser.add_argument("--seconds", type=float, default=90.0, help="training budget")
    parser.add_argument("--trajectories", type=int, default=50_000)
    parser.add_argument("--test-states", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="also write the scores here")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    def dataset(backend: str) -> TrajectoryDataset:
        return load_or_build(DatasetConfig(trajectories=args.trajectories, backend=backend, seed=0))[0]

    train_data = dataset(args.train)
    episodes = table.split_episodes(train_data, 0.2, np.random.default_rng(args.seed))
    test_data = train_data if args.test == args.train else dataset(args.test)
    heldout = episodes.heldout if test_data is train_data else table.split_episodes(
        test_data, 0.2, np.random.default_rng(args.seed)).heldout
    states, labels = table.test_sample(test_data, heldout, args.test_states, np.random.default_rng(args.seed + 1))

    split = make_split()
    memory = RewardMemory(capacity=len(episodes.train))
    memory.add(ablate(train_data.final_states(episodes.train), args.ablation),
               [train_data.said(int(e), "train") for e in episodes.train])
    known = [g for g, n in zip(split.train, memory.labels(split.train).sum(axis=0), strict=True) if n > 0]
    model = RewardModel(RewardModelConfig(architecture=args.architecture, seed=args.seed))  # type: ignore[arg-type]
    config = RewardTrainConfig(max_epochs=300, batches_per_epoch=200, patience=30, val_recent=len(memory),
                               val_fraction=0.05, seed=args.seed)
    print(f"training {args.architecture.upper()} on {len(memory)} final states of {args.train} episodes for "
          f"{args.seconds:.0f} s, then testing on {len(states)} {args.test} states", flush=True)
    fit = table.fit_capped(model, memory, known, config, time.perf_counter() + args.seconds)
    pred = table.predict(model, ablate(states, args.ablation), test_data.goals)
    f1_train, f1_test, by_type, _ = table.f1_scores(pred, labels, test_data.goals)
    test_columns = [i for i, g in enumerate(test_data.goals) if g in set(split.test)]
    p, y = pred[:, test_columns], labels[:, test_columns]
    tp, fp, fn = int((p & y).sum()), int((p & ~y).sum()), int((~p & y).sum())
    scores = {
        "train_backend": args.train, "test_backend": args.test, "architecture": args.architecture,
        "ablation": args.ablation, "seconds": args.seconds, "epochs": fit.epochs, "f1_train": f1_train,
        "f1_test": f1_test, "by_type": by_type, "test_precision": tp / max(tp + fp, 1),
        "test_recall": tp / max(tp + fn, 1),
    }
    print(f"{args.architecture.upper()} trained on {args.train} ({args.ablation}), tested on {args.test}: "
          f"F1 G_train {f1_train:.3f}, G_test {f1_test:.3f} | "
          + " ".join(f"{t} {v:.2f}" for t, v in by_type.items())
          + f" | test goals precision {scores['test_precision']:.2f} recall {scores['test_recall']:.2f}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(scores, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
