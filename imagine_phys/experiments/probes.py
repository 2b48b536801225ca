"""Measurements on a trained run's checkpoint: reward F1 on train and test goals, behavioural adaptation on
Grow-plant goals, and goal embeddings (for t-SNE). Each loads the run with ``load_trainer``.

Reward F1 is computed on the final states the agent stored in its reward memory, labelled by the social partner's
rules on states (the observation oracle): on G_train these include the states the reward function was fitted on, so
F1 train is optimistic, while no test goal was ever said to the agent (F1 test is zero-shot).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class RewardF1:
    train: float
    test: float
    by_type: dict[str, float]
    states: int


def reward_f1(run_dir: str | Path, *, max_states: int = 5000, seed: int = 0) -> RewardF1:
    """Macro F1 of the learned reward (probability > 0.5) against the oracle, per goal set."""
    import torch

    from grammar.split import TYPE_NAMES, make_split
    from imagine_phys.envs.obs_oracle import ObservationOracle
    from imagine_phys.reward.metrics import macro_f1
    from imagine_phys.training.runner import load_trainer

    trainer = load_trainer(run_dir)
    try:
        memory = trainer.reward_memory
        slots = memory.order()
        if len(slots) > max_states:
            slots = np.random.default_rng(seed).choice(slots, max_states, replace=False)
        states = memory.states[slots]
        split = make_split()
        oracle = ObservationOracle()

        def f1(goals: Sequence[str]) -> float:
            if not goals or len(states) == 0:
                return float("nan")
            with torch.no_grad():
                pred = trainer.reward_model.judge_pairs(states, list(goals)).cpu().numpy()
            return macro_f1(pred, oracle.all_pairs(states, list(goals)))

        by_type = {t: f1(split.test_by_type[t]) for t in TYPE_NAMES}
        return RewardF1(f1(split.train), f1(split.test), by_type, len(states))
    finally:
        trainer.close()


def adaptation(run_dir: str | Path, *, episodes_per_goal: int = 5, seed: int = 0,
               backend: str | None = None) -> dict[str, float]:
    """Water vs food brought to the target on Grow-plant test goals (``grow_plant_adaptation``), plus SR there."""
    from imagine_phys.training.evaluation import evaluate, grow_plant_adaptation
    from imagine_phys.training.runner import load_trainer

    trainer = load_trainer(run_dir)
    try:
        env = backend or trainer.config.loop.backend
        result = grow_plant_adaptation(trainer.policy, env, episodes_per_goal=episodes_per_goal, seed=seed)
        from grammar.split import make_split

        plants = list(make_split().test_by_type["type5"])
        sr = evaluate(trainer.policy, env, episodes_per_goal=episodes_per_goal, seed=seed, goals=plants)
        return {**result, "sr_type5": sr.sr_test}
    finally:
        trainer.close()


def final_evaluation(run_dir: str | Path, *, episodes_per_goal: int = 5, seed: int = 0,
                     backend: str | None = None) -> dict[str, float]:
    """SR of a run's final checkpoint on every train and test goal with more greedy episodes per goal than the
    per-epoch evaluation (which uses the run's ``eval_episodes_per_goal``): ``sr_train``, ``sr_test``,
    ``sr_type1``..``sr_type5`` and ``sr_go``/``sr_grasp``/``sr_grow``."""
    from imagine_phys.training.evaluation import evaluate
    from imagine_phys.training.runner import load_trainer

    trainer = load_trainer(run_dir)
    try:
        result = evaluate(trainer.policy, backend or trainer.config.loop.backend, episodes_per_goal=episodes_per_goal,
                          seed=seed)
        return {"sr_train": result.sr_train, "sr_test": result.sr_test,
                **{f"sr_{t}": v for t, v in result.sr_by_type.items()},
                **{f"sr_{p.lower()}": v for p, v in result.sr_by_predicate.items()}}
    finally:
        trainer.close()


def goal_embeddings(run_dir: str | Path, goals: Sequence[str]) -> np.ndarray:
    """(G, embed) embeddings of ``goals`` by the run's language encoder."""
    from imagine_phys.training.runner import load_trainer

    trainer = load_trainer(run_dir)
    try:
        return trainer.reward_model.encode(list(goals)).cpu().numpy()
    finally:
        trainer.close()


def goal_groups() -> list[dict[str, Any]]:
    """Every train and test goal with its predicate, set (train / test) and generalization type."""
    from grammar.split import make_split

    split = make_split()
    rows = [{"goal": g, "predicate": g.split()[0], "set": "train", "type": ""} for g in split.train]
    rows += [{"goal": g, "predicate": g.split()[0], "set": "test", "type": split.type_of(g) or ""}
             for g in split.test]
    return rows
