"""Do fits of MAR that fail on test goals fail together? Train several fits on one split and average them.

Fits of MAR on the same train goals differ widely on test goals (docs/results/physics_reward.md), and no score on
training data picks the good ones. If the fits err in different directions, the mean of their probabilities (an
ensemble) would generalise better than a typical member; if they err alike, it would not. This script answers that,
and also whether the episode split or the initialisation decides a fit: for each split seed it trains ``--members``
fits on the same training states, differing only in their seeds (member 0 uses the split seed, so it is the
``physics`` run of ``scripts/reward_mechanism.py`` at that seed), and scores each member and the ensembles of the
first k members on the same test states (oracle labels at random steps of held-out episodes). An ensemble judges a
pair reached by one of three rules: the members' mean probability is over 0.5 (``mean``), some member says so
(``or``), or most do (``vote``). Precision and recall by type say which way the errors go, and each member's gate
profile (``gate_profile``) says where its attention gates open for each group of goals.

    python scripts/reward_ensemble.py --backend physics --splits 7,8 --members 5 \
        --cache /tmp/ensemble --out docs/results/physics_reward/ensemble_physics.json

Each member's test probabilities are cached under ``--cache`` (float16), so a run cut short resumes at the next
member.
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

from grammar.split import TYPE_NAMES, make_split
from grammar.vocabulary import DEFAULT_VOCABULARY
from imagine_phys.envs.observation import BODY_SIZE, GRIPPER_INDEX, HELD_INDEX, OBJECT_SIZE, SIZE_INDEX, TYPE_SLICE
from imagine_phys.experiments.machine import cpu_model
from imagine_phys.reward import table
from imagine_phys.reward.dataset import DatasetConfig, TrajectoryDataset, load_or_build
from imagine_phys.reward.encoder import ENCODER_KINDS, EncoderKind
from imagine_phys.reward.memory import RewardMemory
from imagine_phys.reward.models import MARHead, RewardArchitecture, RewardModel, RewardModelConfig
from imagine_phys.reward.or_net import OrNetRecipe
from imagine_phys.reward.trainer import RewardTrainConfig, RewardTrainer

RULES = ("mean", "or", "vote")
MEMBER_SEED_STRIDE = 1000  # member j of split s has seed s + 1000 j: distinct from every split seed in use


def member_seed(split_seed: int, member: int) -> int:
    """The seed of member ``member`` on split ``split_seed`` (member 0: the split seed itself)."""
    return split_seed + MEMBER_SEED_STRIDE * member


# Columns of an object's sub-state [body, Δbody, obj, Δobj] (docs/agent.md): what a goal's gate lets through.
_OBJ, _DELTA_OBJ = 2 * BODY_SIZE, 2 * BODY_SIZE + OBJECT_SIZE
GATE_COLUMNS = {"gripper": GRIPPER_INDEX, "size": _OBJ + SIZE_INDEX, "size change": _DELTA_OBJ + SIZE_INDEX,
                "held": _OBJ + HELD_INDEX, "held change": _DELTA_OBJ + HELD_INDEX}


def gate_profile(model: RewardModel) -> dict[str, dict[str, float | None]]:
    """Mean attention gate per goal group (train Grow, train Grasp, test types 3–5) on ``GATE_COLUMNS`` and on the
    type one-hot column of the goal's own object word (where it names a type): where a group's gates open."""
    split = make_split()
    types = DEFAULT_VOCABULARY.types_sorted
    groups = {"train Grow": [g for g in split.train if g.startswith("Grow ")],
              "train Grasp": [g for g in split.train if g.startswith("Grasp ")],
              **{f"test {t}": list(split.test_by_type[t]) for t in ("type3", "type4", "type5")}}
    head = model.head
    assert isinstance(head, MARHead), "gate profiles are for MAR"
    out: dict[str, dict[str, float | None]] = {}
    with torch.no_grad():
        for name, goals in groups.items():
            alpha = torch.sigmoid(head.attention(model.encode(goals))).cpu().numpy()
            row: dict[str, float | None] = {c: float(alpha[:, i].mean()) for c, i in GATE_COLUMNS.items()}
            own = [(i, types.index(g.split()[-1])) for i, g in enumerate(goals) if g.split()[-1] in types]
            row["own type"] = float(np.mean([alpha[i, _OBJ + TYPE_SLICE.start + k] for i, k in own])) if own \
                else None  # the group names categories only
            out[name] = row
    return out


def fit_member(data: TrajectoryDataset, memory: RewardMemory, known: list[str], seed: int, epochs: int,
               or_net: OrNetRecipe, states: np.ndarray, encoder: EncoderKind = "lstm"
               ) -> tuple[np.ndarray, float, float, dict[str, dict[str, float | None]]]:
    """Train one MAR with ``seed`` on the split's training ``memory`` (its ``known`` train goals); its (test
    probabilities (M, G) float16, best validation F1, training seconds, gate profile)."""
    model = RewardModel(RewardModelConfig(architecture=RewardArchitecture.MAR, seed=seed, or_net=or_net,
                                          encoder=encoder))
    config = RewardTrainConfig(max_epochs=epochs, batches_per_epoch=200, patience=epochs, val_recent=len(memory),
                               val_fraction=0.05, seed=seed)
    start = time.perf_counter()
    result = RewardTrainer(model, config).fit(memory, known)
    seconds = time.perf_counter() - start
    probs = np.concatenate([model.prob_pairs(states[i:i + 4096], list(data.goals)).cpu().numpy()
                            for i in range(0, len(states), 4096)])
    return probs.astype(np.float16), float(result.best_score), seconds, gate_profile(model)


def scores(judged: np.ndarray, labels: np.ndarray, goals: tuple[str, ...]) -> dict[str, Any]:
    """F1 on train and test goals and by type of (M, G) bool judgements, and each type's precision and recall
    pooled over its goals' pairs (which way a type's errors go)."""
    f1_train, f1_test, by_type, _ = table.f1_scores(judged, labels, goals)
    column = {g: i for i, g in enumerate(goals)}
    precision, recall = {}, {}
    for t, members in make_split().test_by_type.items():
        cols = [column[g] for g in members if g in column]
        said, true = judged[:, cols], labels[:, cols]
        hits = float((said & true).sum())
        precision[t] = hits / max(float(said.sum()), 1.0)
        recall[t] = hits / max(float(true.sum()), 1.0)
    return {"f1_train": f1_train, "f1_test": f1_test, "by_type": by_type, "precision_by_type": precision,
            "recall_by_type": recall}


def combine(probs: list[np.ndarray], rule: str) -> np.ndarray:
    """(M, G) bool judgements of members' (M, G) probabilities: ``mean`` (their mean over 0.5), ``or`` (any
    member says reached) or ``vote`` (more than half of them do)."""
    if rule == "mean":
        return np.mean([p.astype(np.float32) for p in probs], axis=0) > 0.5
    said = np.stack([p > 0.5 for p in probs])
    if rule == "or":
        return np.asarray(said.any(axis=0))
    if rule == "vote":
        return said.sum(axis=0) > len(probs) / 2
    raise ValueError(f"rule must be one of {RULES}, got {rule!r}")


def run_split(data: TrajectoryDataset, backend: str, split_seed: int, members: int, epochs: int,
              or_net: OrNetRecipe, test_states: int, cache: Path, encoder: EncoderKind = "lstm"
              ) -> dict[str, Any]:
    """Every member of one split (cached ones are read back), each scored alone, and the ensembles of the first
    k = 1..members of them under each of ``RULES``."""
    split = table.split_episodes(data, 0.2, np.random.default_rng(split_seed))
    states, labels = table.test_sample(data, split.heldout, test_states, np.random.default_rng(split_seed + 1))
    goals = tuple(data.goals)
    memory = table.training_memory(data, split.train)  # the members share their training states
    train_goals = make_split().train
    known = [g for g, n in zip(train_goals, memory.labels(train_goals).sum(axis=0), strict=True) if n > 0]
    cache.mkdir(parents=True, exist_ok=True)
    member_rows, all_probs = [], []
    for j in range(members):
        seed = member_seed(split_seed, j)
        variant = "" if encoder == "lstm" else f"_{encoder}"  # the default keeps the names of earlier caches
        path = cache / (f"{backend}_n{len(data)}_{or_net}{variant}_e{epochs}_t{test_states}"
                        f"_split{split_seed}_seed{seed}.npz")
        if path.exists():
            stored = np.load(path)
            probs, val_f1, seconds = stored["probs"], float(stored["val_f1"]), float(stored["seconds"])
            gates = json.loads(str(stored["gates"])) if "gates" in stored else None  # older caches have none
        else:
            probs, val_f1, seconds, gates = fit_member(data, memory, known, seed, epochs, or_net, states, encoder)
            np.savez(path, probs=probs, val_f1=val_f1, seconds=seconds, gates=json.dumps(gates))
        all_probs.append(probs)
        row = {"member": j, "seed": seed, "val_f1": val_f1, "train_seconds": round(seconds, 1),
               **scores(probs > 0.5, labels, goals), "gates": gates}
        member_rows.append(row)
        print(f"split {split_seed} member {j} (seed {seed}): val F1 {val_f1:.3f}, F1 test {row['f1_test']:.2f} "
              + " ".join(f"{t[-1]}:{v:.2f}" for t, v in row["by_type"].items()), flush=True)
    ensembles = [{"members": k, "rule": rule, **scores(combine(all_probs[:k], rule), labels, goals)}
                 for k in range(1, members + 1) for rule in RULES]
    best_val = max(member_rows, key=lambda r: r["val_f1"])
    return {"split": split_seed, "members": member_rows, "ensembles": ensembles,
            "chosen_by_val_f1": {"member": best_val["member"], "f1_test": best_val["f1_test"]}}


def summary(splits: list[dict[str, Any]]) -> dict[str, Any]:
    """Over all splits: mean F1 test (and by type) of single members, and of the full ensembles by rule."""
    def mean(rows: list[dict[str, Any]]) -> dict[str, float]:
        out = {"f1_test": float(np.mean([r["f1_test"] for r in rows]))}
        out.update({t: float(np.mean([r["by_type"][t] for r in rows])) for t in TYPE_NAMES})
        return out

    members = [m for s in splits for m in s["members"]]
    size = min(len(s["members"]) for s in splits)
    full = {rule: mean([e for s in splits for e in s["ensembles"] if e["members"] == size and e["rule"] == rule])
            for rule in RULES}
    return {"single_member": mean(members), "full_ensemble": full, "full_ensemble_members": size,
            "chosen_by_val_f1": float(np.mean([s["chosen_by_val_f1"]["f1_test"] for s in splits])),
            "f1_test_spread_within_split": [float(np.ptp([m["f1_test"] for m in s["members"]])) for s in splits]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backend", choices=("kinematic", "physics"), default="physics")
    parser.add_argument("--splits", default="7,8", help="comma-separated split seeds")
    parser.add_argument("--members", type=int, default=5, help="fits per split")
    parser.add_argument("--epochs", type=int, default=40, help="epochs of 200 batches (fixed: no early stopping)")
    parser.add_argument("--or-net", choices=("sharp", "soft"), default="sharp")
    parser.add_argument("--encoder", choices=ENCODER_KINDS, default="lstm",
                        help="the goal encoder (RewardModelConfig.encoder): lstm (the original's) or bag (word sums)")
    parser.add_argument("--trajectories", type=int, default=50_000)
    parser.add_argument("--test-states", type=int, default=20_000)
    parser.add_argument("--cache", type=Path, required=True, help="where each member's test probabilities go")
    parser.add_argument("--out", type=Path, required=True, help="the JSON written after each split")
    args = parser.parse_args(argv)
    if args.members < 1:
        parser.error("--members must be at least 1")
    torch.set_num_threads(1)
    data = load_or_build(DatasetConfig(trajectories=args.trajectories, backend=args.backend, seed=0))[0]
    splits: list[dict[str, Any]] = []
    for split_seed in (int(s) for s in args.splits.split(",")):
        splits.append(run_split(data, args.backend, split_seed, args.members, args.epochs, args.or_net,
                                args.test_states, args.cache, args.encoder))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({
            "backend": args.backend, "or_net": args.or_net, "encoder": args.encoder, "epochs": args.epochs,
            "members": args.members,
            "trajectories": args.trajectories, "test_states": args.test_states, "cpu": cpu_model(),
            "command": "python scripts/reward_ensemble.py " + " ".join(argv if argv is not None else sys.argv[1:]),
            "summary": summary(splits), "splits": splits}, indent=1) + "\n")
    s = summary(splits)
    print(f"single member F1 test {s['single_member']['f1_test']:.2f}; ensembles of {args.members}: "
          + ", ".join(f"{rule} {v['f1_test']:.2f}" for rule, v in s["full_ensemble"].items())
          + f"; the member chosen by validation F1 {s['chosen_by_val_f1']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
