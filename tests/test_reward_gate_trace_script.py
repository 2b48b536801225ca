"""``scripts/reward_gate_trace.py``: the Go-goal probe is recorded at the traced epochs, for either OR net."""

from __future__ import annotations

import math

import pytest
from script_loader import load_script

from imagine_phys.reward.dataset import DatasetConfig, TrajectoryDataset, build_dataset

gate_trace = load_script("reward_gate_trace")


@pytest.fixture(scope="module")
def small_data() -> TrajectoryDataset:
    return build_dataset(DatasetConfig(trajectories=600, backend="kinematic", seed=3, arenas=200))


@pytest.mark.parametrize("recipe", ["soft", "sharp"])
def test_the_go_probe_is_recorded_at_each_traced_epoch(recipe: str, small_data: TrajectoryDataset,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(gate_trace, "load_or_build", lambda config: (small_data, False))
    run = gate_trace.trace("kinematic", 0, recipe, epochs=2, trajectories=600)
    rows = run["trace"]
    assert [r["epoch"] for r in rows] == [0, 1, 2] and run["or_net"] == recipe
    for r in rows:
        assert 0 < r["gate_x"] < 1 and 0 < r["gate_y"] < 1 and 0 < r["gate_mean"] < 1
        assert 0.0 <= r["prob_go_negative"] <= 1.0 and 0.0 <= r["go_f1"] <= 1.0
    assert rows[0]["gate_x"] != rows[-1]["gate_x"]  # training moved the gates
    assert math.isfinite(run["best_val_f1"]) and len(run["go_f1_at_best"]) == 9


def test_an_unknown_recipe_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        gate_trace.main(["--or-net", "soft,steep"])
    assert exit_info.value.code == 2 and "steep" in capsys.readouterr().err
