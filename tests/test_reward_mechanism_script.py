"""``scripts/reward_mechanism.py``: its training-episode filters, its probes and its report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from script_loader import load_script

from imagine_phys.reward.ablations import ablate
from imagine_phys.reward.dataset import DatasetConfig, TrajectoryDataset, build_dataset
from imagine_phys.reward.models import RewardModel, RewardModelConfig

mechanism = load_script("reward_mechanism")


@pytest.fixture(scope="module")
def kinematic_data() -> TrajectoryDataset:
    return build_dataset(DatasetConfig(trajectories=600, backend="kinematic", seed=3, arenas=200))


def _held_and_open(data: TrajectoryDataset, episodes: np.ndarray) -> np.ndarray:
    final = data.final_states(episodes)
    _, held, _ = mechanism._object_columns(final)
    return held.any(axis=1) & (final[:, 2] <= 0)


def test_exact_release_drops_exactly_the_states_held_with_an_open_gripper(kinematic_data: TrajectoryDataset) -> None:
    episodes = np.arange(len(kinematic_data))
    kept = mechanism.exact_release(kinematic_data, episodes)
    assert not _held_and_open(kinematic_data, kept).any()
    assert len(kept) == len(episodes) - int(_held_and_open(kinematic_data, episodes).sum())
    control = mechanism.drop_random_like_exact_release(kinematic_data, episodes)
    assert len(control) == len(kept) and set(control) <= set(episodes)


def test_mode_filters_keep_only_their_episodes(kinematic_data: TrajectoryDataset) -> None:
    episodes = np.arange(len(kinematic_data))
    assert (kinematic_data.mode[mechanism.expert_only(kinematic_data, episodes)] == 0).all()
    kept = mechanism.no_interrupted(kinematic_data, episodes)
    assert (kinematic_data.mode[kept] != 2).all() and len(kept) < len(episodes)


def test_probe_counts_states_and_a_gripper_blind_reward_does_not_rely_on_it(kinematic_data: TrajectoryDataset) -> None:
    states = ablate(kinematic_data.final_states(), "gripper")
    probe = mechanism.binding_probe(RewardModel(RewardModelConfig(seed=0, or_kind="max")), states)
    assert probe["grasp_gripper_reliance"] == 0.0 and probe["grow_gripper_reliance"] == 0.0
    kind, held, grown = mechanism._object_columns(states)
    assert probe["grasp_gripper_states"] > 0
    fly = (kind == mechanism.DEFAULT_VOCABULARY.types_sorted.index("fly"))
    assert probe["grasp_fly_when_held_states"] == int((fly & held & ~grown).any(axis=1).sum())


def _stored(f1_tests: list[float]) -> dict:  # type: ignore[type-arg]
    stat = {"mean": 0.5, "std": 0.1}
    block = {k: stat for k in ("f1_train", "f1_test", "grasp_fly_when_held", "grasp_fly_when_grown",
                               "grasp_gripper_reliance", "grow_gripper_reliance")}
    block["by_type"] = {f"type{i}": stat for i in range(1, 6)}
    runs = [{"seed": s, "test_physics": {"f1_test": v, "by_type": {f"type{i}": v for i in range(1, 6)}}}
            for s, v in enumerate(f1_tests)]
    return {"epochs": 40, "seeds": list(range(len(f1_tests))),
            "summary": {"best_val_f1": stat, "test_physics": block, "test_kinematic": block}, "runs": runs}


def test_report_has_a_row_per_stored_experiment_and_tests_against_kinematic(tmp_path: Path) -> None:
    (tmp_path / "physics.json").write_text(json.dumps(_stored([0.1, 0.2, 0.15])))
    text = mechanism.report(tmp_path).read_text()
    assert "| `physics` | 40 | 0,1,2 | 0.50 ± 0.10 |" in text and "`kinematic`" not in text.split("\n\n")[1]
    (tmp_path / "kinematic.json").write_text(json.dumps(_stored([0.7, 0.8, 0.75])))
    text = mechanism.report(tmp_path).read_text()
    welch_rows = [line for line in text.splitlines() if line.startswith("| `physics` | -0.60, p < 0.001")]
    assert len(welch_rows) == 1
