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
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from grammar.split import TYPE_NAMES, make_split
from grammar.vocabulary import DEFAULT_VOCABULARY
from imagine_phys.envs.obs_oracle import ObservationOracle
from imagine_phys.envs.observation import GRIPPER_INDEX, HELD_INDEX, POS_SLICE, SIZE_INDEX, TYPE_SLICE, object_offset
from imagine_phys.experiments.aggregate import welch
from imagine_phys.experiments.machine import cpu_model
from imagine_phys.reward import table
from imagine_phys.reward.ablations import ABLATIONS, ablate
from imagine_phys.reward.dataset import (
    EXPERT,
    FRAME_DIM,
    INTERRUPTED,
    NUM_OBJECTS,
    DatasetConfig,
    TrajectoryDataset,
    load_or_build,
)
from imagine_phys.reward.encoder import EncoderKind
from imagine_phys.reward.memory import RewardMemory
from imagine_phys.reward.models import RewardArchitecture, RewardModel, RewardModelConfig
from imagine_phys.reward.or_net import OrNetRecipe
from imagine_phys.reward.trainer import RewardTrainConfig, RewardTrainer, flip_gripper

BACKENDS = ("kinematic", "physics")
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
    _, held, _ = _object_columns(final)
    return episodes[~(held.any(axis=1) & (final[:, GRIPPER_INDEX] <= 0))]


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
    or_net: OrNetRecipe = "sharp"
    """The OR net's recipe: the experiments before ``*-soft-or`` ran on the sharp one (the default then)."""
    restarts: int = 0
    """Extra fits from fresh weights while the best validation F1 is under ``restart_below`` (the best is kept)."""
    restart_below: float = 0.99
    encoder: EncoderKind = "lstm"
    """The goal encoder (``RewardModelConfig.encoder``): the original's LSTM, or ``"bag"`` (sums of word vectors)."""


EXPERIMENTS: dict[str, Experiment] = {
    "physics": Experiment("physics", about="baseline: trained on physics states"),
    "kinematic": Experiment("kinematic", about="baseline: trained on kinematic states"),
    "physics-soft-or": Experiment("physics", or_net="soft", about="fix: the OR net trained as the original's (soft)"),
    "kinematic-soft-or": Experiment("kinematic", or_net="soft",
                                    about="fix: the OR net trained as the original's (soft)"),
    "physics-restarts": Experiment("physics", restarts=2,
                                   about="fix: up to 2 restarts while validation F1 < 0.99, the best kept"),
    "kinematic-restarts": Experiment("kinematic", restarts=2,
                                     about="fix: up to 2 restarts while validation F1 < 0.99, the best kept"),
    "physics-soft-or-restarts": Experiment("physics", or_net="soft", restarts=2,
                                           about="fix: the soft OR net and up to 2 restarts under 0.99"),
    "physics-bag": Experiment("physics", encoder="bag",
                              about="fix: the goal embedding is a sum of word vectors (no LSTM), sharp OR net"),
    "kinematic-bag": Experiment("kinematic", encoder="bag",
                                about="fix: the goal embedding is a sum of word vectors (no LSTM), sharp OR net"),
    "physics-bag-soft-or": Experiment("physics", encoder="bag", or_net="soft",
                                      about="fix: word-vector sums and the soft OR net (the default recipe)"),
    "kinematic-bag-soft-or": Experiment("kinematic", encoder="bag", or_net="soft",
                                        about="fix: word-vector sums and the soft OR net (the default recipe)"),
    "physics-bag-soft-or-restarts": Experiment("physics", encoder="bag", or_net="soft", restarts=2,
                                               about="fix: word sums, the soft OR net, up to 2 restarts under 0.99"),
    "kinematic-bag-soft-or-restarts": Experiment("kinematic", encoder="bag", or_net="soft", restarts=2,
                                                 about="fix: word sums, the soft OR net, up to 2 restarts under 0.99"),
    "physics-gripper": Experiment("physics", ablation="gripper", about="gripper state and delta zeroed"),
    "kinematic-gripper": Experiment("kinematic", ablation="gripper", about="gripper state and delta zeroed"),
    "physics-gripper-scaled": Experiment("physics", ablation="gripper-scaled",
                                         about="e: gripper as 0/1 and its delta as 0/1"),
    "kinematic-exact-release": Experiment("kinematic", exact_release, about="a: kinematic with physics' release"),
    "kinematic-drop-random": Experiment("kinematic", drop_random_like_exact_release,
                                        about="control of a: as many random episodes dropped"),
    "physics-flip-0.005": Experiment("physics", gripper_flip=0.005, about="fix: gripper flipped in 0.5% of states"),
    "physics-flip-0.02": Experiment("physics", gripper_flip=0.02, about="fix: gripper flipped in 2% of states"),
    "physics-flip-0.1": Experiment("physics", gripper_flip=0.1, about="fix: gripper flipped in 10% of states"),
    "kinematic-flip-0.02": Experiment("kinematic", gripper_flip=0.02, about="fix: gripper flipped in 2% of states"),
    "kinematic-flip-0.1": Experiment("kinematic", gripper_flip=0.1, about="fix: gripper flipped in 10% of states"),
    "physics-expert": Experiment("physics", expert_only, about="b: expert-mode episodes only"),
    "kinematic-expert": Experiment("kinematic", expert_only, about="b: expert-mode episodes only"),
    "physics-no-interrupted": Experiment("physics", no_interrupted, about="c: without interrupted episodes"),
    "kinematic-no-interrupted": Experiment("kinematic", no_interrupted, about="c: without interrupted episodes"),
}


def _object_columns(states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kind (M, K) type index, held (M, K), grown (M, K)) of each object slot."""
    kind = np.stack([states[:, object_offset(k) + TYPE_SLICE.start:object_offset(k) + TYPE_SLICE.stop].argmax(1)
                     for k in range(NUM_OBJECTS)], axis=1)
    held = np.stack([states[:, object_offset(k) + HELD_INDEX] > 0 for k in range(NUM_OBJECTS)], axis=1)
    grown = np.stack([states[:, FRAME_DIM + object_offset(k) + SIZE_INDEX] > 0.001 for k in range(NUM_OBJECTS)], axis=1)
    return kind, held, grown


def _said(model: RewardModel, states: np.ndarray, goals: list[str]) -> np.ndarray:
    """(M,) bool: each state judged to reach its own goal."""
    unique = sorted(set(goals))
    column = {g: i for i, g in enumerate(unique)}
    judged = model.judge_pairs(states, unique).numpy()
    return judged[np.arange(len(states)), [column[g] for g in goals]]


def binding_probe(model: RewardModel, states: np.ndarray) -> dict[str, float | int]:
    """How the reward binds verbs to objects and to the gripper, on ``states`` of any backend.

    - ``grasp_fly_when_held`` / ``_when_grown``: "Grasp any fly" judged reached where a fly is held (not grown) /
      grown (not held); "fly" is only heard in Grow goals, so a composing reward says yes, then no.
    - ``grasp_gripper_reliance``: over states holding an object of a type whose "Grasp any <type>" is a train goal,
      the share judged reached minus the share judged reached once the gripper is flipped open. The labels do not
      depend on the gripper, so a reward that reads the held flag has a reliance near 0.
    - ``grow_gripper_reliance``: the same for "Grow any <type>" over grown objects that are not held.
    """
    types = DEFAULT_VOCABULARY.types_sorted
    train = set(make_split().train)
    kind, held, grown = _object_columns(states)
    out: dict[str, float | int] = {}
    fly = types.index("fly")
    for name, mask in (("when_held", held & ~grown), ("when_grown", grown & ~held)):
        rows = np.flatnonzero((mask & (kind == fly)).any(axis=1))
        said = _said(model, states[rows], ["Grasp any fly"] * len(rows)) if len(rows) else np.zeros(0)
        out[f"grasp_fly_{name}"] = float(said.mean()) if len(rows) else float("nan")
        out[f"grasp_fly_{name}_states"] = len(rows)
    for verb, mask in (("grasp", held), ("grow", grown & ~held)):
        rows, slots = np.nonzero(mask)
        goals = [f"{verb.capitalize()} any {types[kind[r, k]]}" for r, k in zip(rows, slots, strict=True)]
        keep = np.array([g in train for g in goals], dtype=bool)
        rows, goals = rows[keep], [g for g, k in zip(goals, keep, strict=True) if k]
        if not len(rows):
            out[f"{verb}_gripper_reliance"], out[f"{verb}_gripper_states"] = float("nan"), 0
            continue
        real = states[rows]
        opened = flip_gripper(torch.from_numpy(real), torch.ones(len(rows), dtype=torch.bool)).numpy()
        out[f"{verb}_gripper_reliance"] = float(_said(model, real, goals).mean() - _said(model, opened, goals).mean())
        out[f"{verb}_gripper_states"] = len(rows)
    return out


def run(name: str, seed: int, epochs: int, trajectories: int, test_states: int, curve_every: int = 0
        ) -> dict[str, Any]:
    """Train one MAR for ``epochs`` × 200 batches and score it on both backends' held-out states (``curve_every``:
    also score it on physics test states every that many epochs, as a learning curve)."""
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
    model = RewardModel(RewardModelConfig(architecture=RewardArchitecture.MAR, seed=seed, or_net=experiment.or_net,
                                          encoder=experiment.encoder))
    config = RewardTrainConfig(max_epochs=epochs, batches_per_epoch=200, patience=epochs, val_recent=len(memory),
                               val_fraction=0.05, seed=seed, gripper_flip=experiment.gripper_flip,
                               restarts=experiment.restarts, restart_below=experiment.restart_below)
    physics = datasets["physics"]
    physics_heldout = split.heldout if physics is train_data else table.split_episodes(
        physics, 0.2, np.random.default_rng(seed)).heldout
    curve: list[dict[str, Any]] = []
    if curve_every > 0:
        curve_states, curve_labels = table.test_sample(physics, physics_heldout, min(test_states, 8000),
                                                       np.random.default_rng(seed + 1))
        curve_states = ablate(curve_states, experiment.ablation)

    fits = [-1]  # the fit under way (0: the first, then each restart), counted from its epoch 0

    def score_curve(epoch: int, val_f1: float, m: RewardModel) -> None:
        fits[0] += epoch == 0
        if curve_every > 0 and epoch % curve_every == 0:
            _, f1_test, by_type, _ = table.f1_scores(table.predict(m, curve_states, physics.goals), curve_labels,
                                                     physics.goals)
            curve.append({"fit": fits[0], "epoch": epoch, "val_f1": val_f1, "f1_test": f1_test, "by_type": by_type})

    start = time.perf_counter()
    result = RewardTrainer(model, config).fit(memory, known, on_epoch_end=score_curve)
    record: dict[str, Any] = {"seed": seed, "or_net": experiment.or_net, "encoder": experiment.encoder,
                              "train_episodes": len(train_episodes),
                              "epochs": result.epochs,
                              "best_epoch": result.best_epoch, "best_val_f1": result.best_score,
                              "fit_val_f1": list(result.fit_scores), "kept_fit": result.kept_fit,
                              "train_seconds": round(time.perf_counter() - start, 1)}
    if curve:
        record["curve_physics_test"] = curve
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
    out: dict[str, Any] = {"best_val_f1": table.aggregate([float(r["best_val_f1"]) for r in runs])}
    for backend in BACKENDS:
        rows = [r[f"test_{backend}"] for r in runs]
        keys = ["f1_train", "f1_test", "grasp_fly_when_held", "grasp_fly_when_grown", "grasp_gripper_reliance",
                "grow_gripper_reliance"]
        block: dict[str, Any] = {k: table.aggregate([float(row[k]) for row in rows]) for k in keys}
        block["by_type"] = {t: table.aggregate([float(row["by_type"][t]) for row in rows])
                            for t in TYPE_NAMES}
        out[f"test_{backend}"] = block
    return out


def training_statistics(trajectories: int) -> dict[str, dict[str, float]]:
    """Per backend, over the final states of train-goal episodes (what MAR is trained on): how the gripper, holding
    and growth co-occur, how far grown objects moved, and whether the descriptions agree with the observation oracle
    (the test labels)."""
    out: dict[str, dict[str, float]] = {}
    for backend in BACKENDS:
        data = load_or_build(DatasetConfig(trajectories=trajectories, backend=backend, seed=0))[0]
        episodes = np.flatnonzero(table.train_goal_episodes(data))
        final = data.final_states(episodes)
        _, held, grown = _object_columns(final)
        closed = final[:, GRIPPER_INDEX] > 0
        any_held = np.asarray(held.any(axis=1))
        any_grown = np.asarray(grown.any(axis=1))
        moved = np.stack([np.hypot(final[:, FRAME_DIM + object_offset(k) + POS_SLICE.start],
                                   final[:, FRAME_DIM + object_offset(k) + POS_SLICE.start + 1])
                          for k in range(NUM_OBJECTS)], axis=1) > 0.01
        oracle = ObservationOracle().all_pairs(final, list(data.goals))
        out[backend] = {
            "episodes": float(len(episodes)),
            "p_closed_given_held": float(closed[any_held].mean()),
            "held_with_gripper_open": float((any_held & ~closed).sum()),
            "p_closed_given_not_held": float(closed[~any_held].mean()),
            "p_held_given_grown": float(any_held[any_grown].mean()),
            "p_closed_given_grown": float(closed[any_grown].mean()),
            "p_grown_object_moved": float(moved[grown].mean()),
            "p_other_object_moved": float(moved[~grown & ~held].mean()),
            "label_disagreements": float((oracle != data.final_said[episodes]).sum()),
        }
    return out


def per_seed(out: Path, name: str) -> dict[str, list[float]]:
    """Per-seed F1 test and types 3-5 on physics test states of a stored experiment ({} if none)."""
    path = out / f"{name}.json"
    if not path.exists():
        return {}
    runs = json.loads(path.read_text())["runs"]
    values = {"f1_test": [float(r["test_physics"]["f1_test"]) for r in runs]}
    for t in ("type3", "type4", "type5"):
        values[t] = [float(r["test_physics"]["by_type"][t]) for r in runs]
    return values


def report(out: Path) -> Path:
    """``<out>/summary.md``: one row per stored experiment, mean ± std over its seeds, scored on physics test
    states (and F1 test on kinematic ones)."""

    def cell(stat: dict[str, float | None]) -> str:
        return "–" if stat["mean"] is None else f"{stat['mean']:.2f} ± {stat['std']:.2f}"

    lines = ["| experiment | epochs | seeds | val F1 (train goals) | F1 test, physics | type 3 | type 4 | type 5 | "
             "F1 test, kinematic | Grasp fly: held / grown | gripper reliance: Grasp / Grow |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in EXPERIMENTS:
        path = out / f"{name}.json"
        if not path.exists():
            continue
        data = json.loads(path.read_text())
        phys, kin = data["summary"]["test_physics"], data["summary"]["test_kinematic"]
        lines.append(
            f"| `{name}` | {data['epochs']} | {','.join(str(s) for s in data['seeds'])} | "
            f"{cell(data['summary']['best_val_f1'])} | "
            f"{cell(phys['f1_test'])} | " + " | ".join(cell(phys["by_type"][t]) for t in ("type3", "type4", "type5"))
            + f" | {cell(kin['f1_test'])} | {cell(phys['grasp_fly_when_held'])} / {cell(phys['grasp_fly_when_grown'])}"
            f" | {cell(phys['grasp_gripper_reliance'])} / {cell(phys['grow_gripper_reliance'])} |")
    lines += ["", "Welch's t-test of each experiment against `kinematic` (trained on kinematic states), per-seed "
              "values on physics test states:", "",
              "| experiment | F1 test | type 3 | type 4 | type 5 |", "|---|---|---|---|---|"]
    reference = per_seed(out, "kinematic")
    for name in EXPERIMENTS:
        values = per_seed(out, name)
        if name == "kinematic" or not values or not reference:
            continue
        lines.append(f"| `{name}` | " + " | ".join(
            f"{np.mean(values[m]) - np.mean(reference[m]):+.2f}, {welch(values[m], reference[m]).format()}"
            for m in ("f1_test", "type3", "type4", "type5")) + " |")
    path = out / "summary.md"
    path.write_text("Written by `python scripts/reward_mechanism.py --report` from the JSON files beside it "
                    "(MAR, epochs of 200 batches, mean ± population std over seeds; scores on physics test "
                    "states unless marked kinematic).\n\n" + "\n".join(lines) + "\n")
    return path


def write(args: argparse.Namespace, name: str, runs: list[dict[str, Any]]) -> Path:
    """``<out>/<name>.json``: the experiment, its budget, the summary over seeds and every run."""
    experiment = EXPERIMENTS[name]
    result = {"experiment": name, "about": experiment.about, "train_backend": experiment.train_backend,
              "ablation": experiment.ablation, "gripper_flip": experiment.gripper_flip, "epochs": args.epochs,
              "encoder": experiment.encoder, "or_net": experiment.or_net,
              "restarts": experiment.restarts, "restart_below": experiment.restart_below,
              "batches_per_epoch": 200, "trajectories": args.trajectories, "test_states": args.test_states,
              "curve_every": args.curve_every,
              "seeds": [r["seed"] for r in runs], "threads": 1, "cpu": cpu_model(),
              "command": "python scripts/reward_mechanism.py " + " ".join(sys.argv[1:]),
              "summary": summarise(runs), "runs": runs}
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{name}.json"
    path.write_text(json.dumps(result, indent=1) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", choices=sorted(EXPERIMENTS), action="append",
                        help="repeatable; default: every experiment")
    parser.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated")
    parser.add_argument("--epochs", type=int, default=40, help="epochs of 200 batches (fixed: no early stopping)")
    parser.add_argument("--trajectories", type=int, default=50_000)
    parser.add_argument("--test-states", type=int, default=20_000)
    parser.add_argument("--out", type=Path, default=Path("docs/results/physics_reward"))
    parser.add_argument("--curve-every", type=int, default=0,
                        help="also score on physics test states every N epochs (a learning curve; 0: off)")
    parser.add_argument("--list", action="store_true", help="print the experiments and exit")
    parser.add_argument("--report", action="store_true", help="write <out>/summary.md from the stored JSON and exit")
    parser.add_argument("--stats", action="store_true",
                        help="print (and write to <out>/training_statistics.json) the training states' statistics")
    args = parser.parse_args(argv)
    if args.list:
        for name, experiment in EXPERIMENTS.items():
            print(f"{name:26s} {experiment.about}")
        return 0
    if args.report:
        print(report(args.out).read_text())
        return 0
    if args.stats:
        stats = training_statistics(args.trajectories)
        print(f"{'':28s}" + "".join(f"{b:>12s}" for b in BACKENDS))
        for key in stats[BACKENDS[0]]:
            print(f"{key:28s}" + "".join(f"{stats[b][key]:12.4g}" for b in BACKENDS))
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "training_statistics.json").write_text(json.dumps(stats, indent=1) + "\n")
        return 0
    assert set(ABLATIONS) >= {e.ablation for e in EXPERIMENTS.values()}
    torch.set_num_threads(1)
    seeds = [int(s) for s in args.seeds.split(",")]
    names = args.experiment or list(EXPERIMENTS)
    stored: dict[str, dict[int, dict[str, Any]]] = {}
    for name in names:
        path = args.out / f"{name}.json"
        old = json.loads(path.read_text()) if path.exists() else {}
        same = all(old.get(k) == getattr(args, k) for k in ("epochs", "test_states", "curve_every"))
        stored[name] = {r["seed"]: r for r in old.get("runs", [])} if same else {}
    for seed in seeds:  # seed-major: a run cut short still holds every experiment at the seeds it finished
        for name in names:
            runs = stored[name]
            if seed in runs:
                continue
            runs[seed] = run(name, seed, args.epochs, args.trajectories, args.test_states, args.curve_every)
            r = runs[seed]
            print(f"{name} seed {seed}: " + " | ".join(
                f"{b}: F1 test {r[f'test_{b}']['f1_test']:.2f} "
                + " ".join(f"{t[-1]}:{v:.2f}" for t, v in r[f"test_{b}"]["by_type"].items())
                + f" fly held {r[f'test_{b}']['grasp_fly_when_held']:.2f}"
                f" grown {r[f'test_{b}']['grasp_fly_when_grown']:.2f}"
                f" gripper reliance grasp {r[f'test_{b}']['grasp_gripper_reliance']:.2f}"
                f" grow {r[f'test_{b}']['grow_gripper_reliance']:.2f}"
                for b in BACKENDS), flush=True)
            write(args, name, [runs[s] for s in sorted(runs)])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
