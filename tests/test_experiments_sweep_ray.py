"""The Ray Tune bridge of sweeps (``imagine_phys.experiments.sweep_ray``) without Ray, which is an optional extra
(``test_experiments_ray.py`` runs a real Tune sweep where it is installed): the trainable rebuilds its trial from
the payload, reports every epoch's numbers, and reports where a finished trial stands; no trials start no Ray."""

from __future__ import annotations

import os
import sys
import types
from pathlib import Path
from typing import Any

import pytest

from imagine_phys.experiments import sweep_ray
from imagine_phys.experiments.sweep_spec import REPORTED, spec_from_dict
from imagine_phys.training.config import TrainConfig


@pytest.fixture
def reports(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    """What the trainable hands ``ray.tune.report``, through stand-in ``ray`` and ``ray.tune`` modules."""
    sent: list[dict[str, Any]] = []
    tune = types.ModuleType("ray.tune")
    tune.report = sent.append  # type: ignore[attr-defined]
    ray = types.ModuleType("ray")
    ray.tune = tune  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "ray", ray)
    monkeypatch.setitem(sys.modules, "ray.tune", tune)
    return sent


def test_trainable_reports_each_epoch_then_where_a_finished_trial_stands(tmp_path: Path,
                                                                         reports: list[dict[str, Any]]) -> None:
    config = TrainConfig().with_overrides(epochs=1, episodes_per_epoch=24, updates_per_cycle=2,
                                          eval_episodes_per_goal=0)
    run_dir = tmp_path / "cgh_s0"
    payload = {"cgh_s0": {"condition": "cgh", "seed": 0, "config": config.to_dict(), "run_dir": str(run_dir)}}
    trainable = sweep_ray._trainable_for(payload, threads=1)
    trainable({"trial": "cgh_s0"})
    assert len(reports) == 1 and set(reports[0]) <= set(REPORTED)
    assert reports[0]["epoch"] == 1 and reports[0]["episodes"] == 24
    assert all(isinstance(v, (int, float)) for v in reports[0].values())
    assert (run_dir / "checkpoint.pt").is_file() and (run_dir / "sweep_trial.json").is_file()  # the payload's dir
    trainable({"trial": "cgh_s0"})  # finished: nothing left to train, one report of where it stands
    assert len(reports) == 2 and reports[1]["epoch"] == 1 and reports[1]["episodes"] == 24


def test_no_trials_start_no_ray(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # importing ray would raise
    spec = spec_from_dict({"name": "empty", "seeds": [0], "out": str(tmp_path), "conditions": [{"name": "none"}]})
    assert sweep_ray.run_on_ray(spec, [], {}) == []


def test_a_local_ray_keeps_its_workers_at_the_drivers_priority(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ray's workers would nice themselves to 15 (any other job then starves the trials): a locally started Ray gets
    ``RAY_worker_niceness=0`` unless the user set it."""
    seen: list[tuple[str | None, dict[str, Any]]] = []
    ray = types.ModuleType("ray")
    def init(**kwargs: Any) -> None:
        seen.append((os.environ.get(sweep_ray.WORKER_NICENESS_ENV), kwargs))

    ray.init = init  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "ray", ray)
    monkeypatch.delenv(sweep_ray.WORKER_NICENESS_ENV, raising=False)
    sweep_ray.start_local_ray(2)
    assert seen == [("0", {"num_cpus": 2, "include_dashboard": False})]
    monkeypatch.setenv(sweep_ray.WORKER_NICENESS_ENV, "15")  # the user's choice stands
    sweep_ray.start_local_ray(2)
    assert seen[-1][0] == "15"
