"""scripts/reward_ensemble.py: members share a split and test states, an ensemble of one is its member, and a
rerun reads the members back from the cache instead of training them again."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from script_loader import load_script

from imagine_phys.reward.dataset import DatasetConfig, TrajectoryDataset, build_dataset

ensemble = load_script("reward_ensemble")


@pytest.fixture(scope="module")
def data() -> TrajectoryDataset:
    return build_dataset(DatasetConfig(trajectories=400, backend="kinematic", seed=5, arenas=200))


def test_members_ensembles_and_the_cache(data: TrajectoryDataset, tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    first = ensemble.run_split(data, "kinematic", 3, members=2, epochs=1, or_net="sharp", test_states=300,
                               cache=tmp_path)
    seeds = [m["seed"] for m in first["members"]]
    assert seeds == [3, 3 + ensemble.MEMBER_SEED_STRIDE]
    assert len(list(tmp_path.glob("*.npz"))) == 2
    alone = first["members"][0]
    assert first["ensembles"][0]["f1_test"] == alone["f1_test"]
    assert first["ensembles"][0]["by_type"] == alone["by_type"]
    assert [e["members"] for e in first["ensembles"]] == [1, 2]
    probs = [np.load(p)["probs"] for p in sorted(tmp_path.glob("*.npz"))]
    assert probs[0].shape == (300, len(data.goals)) and not np.array_equal(probs[0], probs[1])  # two fits

    def no_training(*args: object, **kwargs: object) -> None:
        raise AssertionError("a cached member was trained again")

    monkeypatch.setattr(ensemble, "fit_member", no_training)
    again = ensemble.run_split(data, "kinematic", 3, members=2, epochs=1, or_net="sharp", test_states=300,
                               cache=tmp_path)
    assert again["members"] == first["members"] and again["ensembles"] == first["ensembles"]
    s = ensemble.summary([first])
    assert s["single_member"]["f1_test"] == pytest.approx(
        (first["members"][0]["f1_test"] + first["members"][1]["f1_test"]) / 2)
