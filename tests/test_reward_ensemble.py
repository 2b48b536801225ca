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
    own = ("member", "seed", "val_f1", "train_seconds", "gates")
    alone = {k: v for k, v in first["members"][0].items() if k not in own}
    of_one = [e for e in first["ensembles"] if e["members"] == 1]
    assert [e["rule"] for e in of_one] == list(ensemble.RULES)
    for e in of_one:  # under every rule, an ensemble of one judges as its member does
        assert {k: v for k, v in e.items() if k not in ("members", "rule")} == alone
    assert [e["members"] for e in first["ensembles"]] == [1] * 3 + [2] * 3
    gates = first["members"][0]["gates"]
    assert set(gates) == {"train Grow", "train Grasp", "test type3", "test type4", "test type5"}
    assert all(0.0 < v < 1.0 for row in gates.values() for v in row.values() if v is not None)
    assert gates["test type3"]["own type"] is None and gates["test type5"]["own type"] is not None
    probs = [np.load(p)["probs"] for p in sorted(tmp_path.glob("*.npz"))]
    assert probs[0].shape == (300, len(data.goals)) and not np.array_equal(probs[0], probs[1])  # two fits

    def no_training(*args: object, **kwargs: object) -> None:
        raise AssertionError("a cached member was trained again")

    monkeypatch.setattr(ensemble, "fit_member", no_training)
    again = ensemble.run_split(data, "kinematic", 3, members=2, epochs=1, or_net="sharp", test_states=300,
                               cache=tmp_path)
    assert again["members"] == first["members"] and again["ensembles"] == first["ensembles"]
    monkeypatch.undo()
    bag = ensemble.run_split(data, "kinematic", 3, members=1, epochs=1, or_net="sharp", test_states=300,
                             cache=tmp_path, encoder="bag")
    assert len(list(tmp_path.glob("*_bag_*.npz"))) == 1  # a variant never reads the default's members
    assert bag["members"][0]["seed"] == 3
    lstm_probs = np.load(next(p for p in tmp_path.glob("*seed3.npz") if "_bag_" not in p.name))["probs"]
    assert not np.array_equal(np.load(next(tmp_path.glob("*_bag_*.npz")))["probs"], lstm_probs)
    s = ensemble.summary([first])
    assert s["single_member"]["f1_test"] == pytest.approx(
        (first["members"][0]["f1_test"] + first["members"][1]["f1_test"]) / 2)


def test_rules_combine_members_as_named() -> None:
    probs = [np.array([[0.9, 0.2, 0.6]]), np.array([[0.3, 0.1, 0.6]]), np.array([[0.2, 0.7, 0.1]])]
    assert ensemble.combine(probs, "mean").tolist() == [[False, False, False]]  # means 0.47, 0.33, 0.43
    assert ensemble.combine(probs, "or").tolist() == [[True, True, True]]
    assert ensemble.combine(probs, "vote").tolist() == [[False, False, True]]
    with pytest.raises(ValueError, match="rule must be one of"):
        ensemble.combine(probs, "max")


def test_precision_and_recall_by_type_pool_the_types_goals() -> None:
    from grammar.split import make_split

    goals = tuple(make_split().test_by_type["type5"])
    labels = np.zeros((4, len(goals)), dtype=bool)
    labels[:2, 0] = True
    judged = np.zeros_like(labels)
    judged[0, 0] = judged[3, 1] = True  # one hit, one false alarm, one miss
    s = ensemble.scores(judged, labels, goals)
    assert s["precision_by_type"]["type5"] == 0.5 and s["recall_by_type"]["type5"] == 0.5
