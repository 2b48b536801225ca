"""Why MAR trained on physics states does not generalise: one experiment per hypothesis, over several seeds.

Each experiment trains MAR on the final states of one backend's train-goal episodes (the reward table protocol:
``imagine_phys.reward.table``), optionally restricted to some episodes or with a state transform applied to train
and test states alike, for a fixed number of epochs (no wall-clock budget, so a run is the same on any machine),
then scores it on held-out states of *both* backends and probes how it binds a verb to an object word:

- ``grasp_fly_when_held``: P("Grasp any fly" judged reached | a fly is held and has not grown);
- ``grasp_fly_when_grown``: P("Grasp any fly" judged reached | a fly has grown and is not held).

"fly" is only ever heard in Grow goals, so a reward that composes words says yes to the first and no to the second.
The write-up is docs/results/physics_reward.md.

    python scripts/reward_mechanism.py --experiment physics --seeds 0,1,2,3,4
    python scripts/reward_mechanism.py --list
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from grammar.split import TYPE_NAMES, make_split
from grammar.vocabulary import DEFAULT_VOCABULARY
from imagine_phys.envs.observation import HELD_INDEX, SIZE_INDEX, TYPE_SLICE, object_offset
from imagine_phys.reward import table
from imagine_phys.reward.ablations import ABLATIONS, ablate
from imagine_phys.reward.dataset import EXPERT, INTERRUPTED, DatasetConfig, TrajectoryDataset, load_or_build
from imagine_phys.reward.memory import RewardMemory
from imagine_phys.reward.models import RewardArchitecture, RewardModel, RewardModelConfig
from imagine_phys.reward.trainer import RewardTrainConfig

BACKENDS = ("kinematic", "physics")
NUM_OBJECTS = 3
FRAME = 120
EpisodeFilter = Callable[[TrajectoryDataset, np.ndarray], np.ndarray]


def keep_all(dataset: TrajectoryDataset, episodes: np.ndarray) -> np.ndarray:
    """Every training episode (the reward table's set)."""
    return episodes


def expert_only(dataset: TrajectoryDataset, episodes: np.ndarray) -> np.ndarray:
    """Only episodes in which the expert pursued the organised goal to the end (hypothesis b)."""
    return episodes[dataset.mode[episodes] == EXPERT]


def no_interrupted(dataset: TrajectoryDataset, episodes: np.ndarray) -> np.ndarray:
    """Without the episodes that switch to random actions part-way (hypothesis c)."""
    return episodes[dataset.mode[episodes] != INTERRUPTED]


def exact_release(dataset: TrajectoryDataset, episodes: np.ndarray) -> np.ndarray:
    """Without the episodes whose final state holds an object with the gripper open: "closed ⇔ an object is held"
    then holds in every training state, as it does on physics (hypothesis a)."""
    final = dataset.final_states(episodes)
    held = np.stack([final[:, object_offset(k) + HELD_INDEX] > 0 for k in range(NUM_OBJECTS)], axis=1).any(axis=1)
    return episodes[~(held & (final[:, 2] <= 0))]


def drop_random_like_exact_release(dataset: TrajectoryDataset, episodes: np.ndarray) -> np.ndarray:
    """The control of ``exact_release``: as many episodes dropped, chosen at random (seeded)."""
    dropped = len(episodes) - len(exact_release(dataset, episodes))
    rng = np.random.default_rng(len(episodes))
    return np.sort(rng.choice(episodes, size=len(episodes) - dropped, replace=False))


@dataclass(frozen=True)
class Experiment:
    """What MAR is trained on: a backend's training episodes, filtered, with a transform of train and test states."""

    train_backend: str
    episodes: EpisodeFilter = keep_all
    ablation: str = "none"
    about: str = ""
    gripper_flip: float = 0.0


EXPERIMENTS: dict[str, Experiment] = {
    "physics": Experiment("physics", about="baseline: trained on physics states"),
    "kinematic": Experiment("kinematic", about="baseline: trained on kinematic states"),
    "physics-gripper": Experiment("physics", ablation="gripper", about="gripper state and delta zeroed"),
    "kinematic-gripper": Experiment("kinematic", ablation="gripper", about="gripper state and delta zeroed"),
    "kinematic-exact-release": Experiment("kinematic", exact_release, about="a: kinematic with physics' release"),
    "kinematic-drop-random": Experiment("kinematic", drop_random_like_exact_release,
                                        about="control of a: as many random episodes dropped"),
    "physics-flip-0.005": Experiment("physics", gripper_flip=0.005, about="fix: gripper flipped in 0.5% of states"),
    "physics-flip-0.02": Experiment("physics", gripper_flip=0.02, about="fix: gripper flipped in 2% of states"),
    "physics-flip-0.1": Experiment("physics", gripper_flip=0.1, about="fix: gripper flipped in 10% of states"),
    "kinematic-flip-0.02": Experiment("kinematic", gripper_flip=0.02, about="fix: gripper flipped in 2% of states"),
    "physics-expert": Experiment("physics", expert_only, about="b: expert-mode episodes only"),
    "kinematic-expert": Experiment("kinematic", expert_only, about="b: expert-mode episodes only"),
    "physics-no-interrupted": Experiment("physics", no_interrupted, about="c: without interrupted episodes"),
    "kinematic-no-interrupted": Experiment("kinematic", no_interrupted, about="c: without interrupted episodes"),
}


def binding_probe(model: RewardModel, states: np.ndarray) -> dict[str, float | int]:
    """How "Grasp any fly" is judged on states where a fly is held (and not grown), and where one grew (not held)."""
    fly = DEFAULT_VOCABULARY.types_sorted.index("fly")
    kind = np.stack([states[:, object_offset(k) + TYPE_SLICE.start:object_offset(k) + TYPE_SLICE.stop].argmax(1)
                     for k in range(NUM_OBJECTS)], axis=1)
    held = np.stack([states[:, object_offset(k) + HELD_INDEX] > 0 for k in range(NUM_OBJECTS)], axis=1)
    grown = np.stack([states[:, FRAME + object_offset(k) + SIZE_INDEX] > 0.001 for k in range(NUM_OBJECTS)], axis=1)
    out: dict[str, float | int] = {}
    for name, mask in (("when_held", held & ~grown), ("when_grown", grown & ~held)):
        rows = np.flatnonzero((mask & (kind == fly)).any(axis=1))
        said = model.judge_pairs(states[rows], ["Grasp any fly"]).numpy()[:, 0] if len(rows) else np.zeros(0)
        out[f"grasp_fly_{name}"] = float(said.mean()) if len(rows) else float("nan")
        out[f"grasp_fly_{name}_states"] = len(rows)
    return out


def run(name: str, seed: int, epochs: int, trajectories: int, test_states: int) -> dict[str, Any]:
    """Train one MAR for ``epochs`` × 200 batches and score it on both backends' held-out states."""
    experiment = EXPERIMENTS[name]
    datasets = {b: load_or_build(DatasetConfig(trajectories=trajectories, backend=b, seed=0))[0] for b in BACKENDS}
    train_data = datasets[experiment.train_backend]
    split = table.split_episodes(train_data, 0.2, np.random.default_rng(seed))
    train_episodes = experiment.episodes(train_data, split.train)
    memory = RewardMemory(capacity=len(train_episodes))
    memory.add(ablate(train_data.final_states(train_episodes), experiment.ablation),
               [train_data.said(int(e), "train") for e in train_episodes])
    goals = make_split()
    known = [g for g, n in zip(goals.train, memory.labels(goals.train).sum(axis=0), strict=True) if n > 0]
    model = RewardModel(RewardModelConfig(architecture=RewardArchitecture.MAR, seed=seed))
    config = RewardTrainConfig(max_epochs=epochs, batches_per_epoch=200, patience=epochs, val_recent=len(memory),
                               val_fraction=0.05, seed=seed, gripper_flip=experiment.gripper_flip)
    start = time.perf_counter()
    fit = table.fit_capped(model, memory, known, config)
    record: dict[str, Any] = {"seed": seed, "train_episodes": len(train_episodes), "epochs": fit.epochs,
                                 "best_epoch": fit.best_epoch, "train_seconds": round(time.perf_counter() - start, 1)}
    for backend, data in datasets.items():
        heldout = split.heldout if data is train_data else table.split_episodes(
            data, 0.2, np.random.default_rng(seed)).heldout
        states, labels = table.test_sample(data, heldout, test_states, np.random.default_rng(seed + 1))
        states = ablate(states, experiment.ablation)
        f1_train, f1_test, by_type, _ = table.f1_scores(table.predict(model, states, data.goals), labels, data.goals)
        record[f"test_{backend}"] = {"f1_train": f1_train, "f1_test": f1_test, "by_type": by_type,
                                     **binding_probe(model, states)}
    return record


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean and population std over seeds of every score, per test backend."""
    out: dict[str, Any] = {}
    for backend in BACKENDS:
        rows = [r[f"test_{backend}"] for r in runs]
        keys = ["f1_train", "f1_test", "grasp_fly_when_held", "grasp_fly_when_grown"]
        block: dict[str, Any] = {k: table.aggregate([float(row[k]) for row in rows]) for k in keys}
        block["by_type"] = {t: table.aggregate([float(row["by_type"][t]) for row in rows])
                            for t in TYPE_NAMES}
        out[f"test_{backend}"] = block
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", choices=sorted(EXPERIMENTS), action="append",
                        help="repeatable; default: every experiment")
    parser.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated")
    parser.add_argument("--epochs", type=int, default=40, help="epochs of 200 batches (fixed: no early stopping)")
    parser.add_argument("--trajectories", type=int, default=50_000)
    parser.add_argument("--test-states", type=int, default=20_000)
    parser.add_argument("--out", type=Path, default=Path("docs/results/physics_reward"))
    parser.add_argument("--list", action="store_true", help="print the experiments and exit")
    args = parser.parse_args(argv)
    if args.list:
        for name, experiment in EXPERIMENTS.items():
            print(f"{name:26s} {experiment.about}")
        return 0
    assert set(ABLATIONS) >= {e.ablation for e in EXPERIMENTS.values()}
    torch.set_num_threads(1)
    seeds = [int(s) for s in args.seeds.split(",")]
    for name in args.experiment or list(EXPERIMENTS):
        path = args.out / f"{name}.json"
        stored = json.loads(path.read_text()) if path.exists() else {}
        runs = {r["seed"]: r for r in stored.get("runs", []) if stored.get("epochs") == args.epochs}
        for seed in seeds:
            if seed in runs:
                continue
            runs[seed] = run(name, seed, args.epochs, args.trajectories, args.test_states)
            r = runs[seed]
            print(f"{name} seed {seed}: " + " | ".join(
                f"{b}: F1 test {r[f'test_{b}']['f1_test']:.2f} "
                + " ".join(f"{t[-1]}:{v:.2f}" for t, v in r[f"test_{b}"]["by_type"].items())
                + f" fly held {r[f'test_{b}']['grasp_fly_when_held']:.2f}"
                f" grown {r[f'test_{b}']['grasp_fly_when_grown']:.2f}"
                for b in BACKENDS), flush=True)
            ordered = [runs[s] for s in sorted(runs)]
            result = {"experiment": name, "about": EXPERIMENTS[name].about,
                      "train_backend": EXPERIMENTS[name].train_backend, "ablation": EXPERIMENTS[name].ablation,
                      "gripper_flip": EXPERIMENTS[name].gripper_flip,
                      "epochs": args.epochs, "batches_per_epoch": 200, "trajectories": args.trajectories,
                      "test_states": args.test_states, "seeds": sorted(runs), "threads": 1,
                      "cpu": platform.processor() or platform.machine(), "summary": summarise(ordered),
                      "runs": ordered}
            args.out.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
