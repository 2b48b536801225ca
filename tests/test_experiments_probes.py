"""Measurements on a trained run (``imagine_phys.experiments.probes``), on one tiny run trained here: reward F1 per
goal set on the stored final states, Grow-plant adaptation, the run's goal embeddings, and the goal table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grammar.split import TYPE_NAMES, make_split
from imagine_phys.experiments import probes
from imagine_phys.training.config import TrainConfig
from imagine_phys.training.runner import load_trainer, train

EPISODES = 24


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("probe_run")
    config = TrainConfig().with_overrides(epochs=1, episodes_per_epoch=EPISODES, updates_per_cycle=2,
                                          eval_episodes_per_goal=0)
    train(config, out, show_progress=False)
    return out


def test_reward_f1_on_the_stored_final_states(run_dir: Path) -> None:
    full = probes.reward_f1(run_dir)
    assert 0 < full.states <= EPISODES  # one final state per episode at most
    assert set(full.by_type) == set(TYPE_NAMES)
    assert 0.0 <= full.train <= 1.0  # 24 episodes reach some train goals
    for value in (full.test, *full.by_type.values()):  # undefined (NaN) where a set is neither reached nor predicted
        assert np.isnan(value) or 0.0 <= value <= 1.0
    few = probes.reward_f1(run_dir, max_states=5, seed=1)
    again = probes.reward_f1(run_dir, max_states=5, seed=1)  # a seeded subsample
    values = lambda r: [r.train, r.test, *r.by_type.values()]  # noqa: E731
    assert few.states == again.states == 5 and np.array_equal(values(few), values(again), equal_nan=True)


def test_adaptation_counts_every_grow_plant_test_goal(run_dir: Path) -> None:
    result = probes.adaptation(run_dir, episodes_per_goal=1)
    assert set(result) == {"water", "food", "episodes", "sr_type5"}
    assert result["episodes"] == len(make_split().test_by_type["type5"])
    assert all(0.0 <= result[k] <= 1.0 for k in ("water", "food", "sr_type5"))


def test_goal_embeddings_are_the_runs_encoder(run_dir: Path) -> None:
    goals = ["Go top", "Grasp red cat", "Grow any plant"]
    emb = probes.goal_embeddings(run_dir, goals)
    trainer = load_trainer(run_dir)
    try:
        expected = trainer.reward_model.encode(goals).cpu().numpy()
    finally:
        trainer.close()
    assert emb.shape == (3, expected.shape[1]) and np.array_equal(emb, expected)
    assert not np.allclose(emb[0], emb[1])  # one embedding per goal


def test_goal_groups_list_every_goal_with_its_predicate_set_and_type() -> None:
    split = make_split()
    rows = probes.goal_groups()
    assert [r["goal"] for r in rows] == [*split.train, *split.test]
    assert all(r["predicate"] == r["goal"].split()[0] and r["predicate"] in ("Go", "Grasp", "Grow") for r in rows)
    train_rows, test_rows = rows[: len(split.train)], rows[len(split.train) :]
    assert {r["set"] for r in train_rows} == {"train"} and {r["type"] for r in train_rows} == {""}
    assert {r["set"] for r in test_rows} == {"test"} and {r["type"] for r in test_rows} == set(TYPE_NAMES)
