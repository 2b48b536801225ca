"""A tiny sweep through Ray Tune locally (skipped where ray is not installed: it is the optional [sweep] extra)."""

import os
from pathlib import Path

import pytest

pytest.importorskip("ray")
pytest.importorskip("ray.tune")

from imagine_phys.experiments.sweep import run_sweep
from imagine_phys.experiments.sweep_spec import TrialState, spec_from_dict, trial_state


def test_sweep_runs_as_ray_tune_trials_and_resumes(tmp_path: Path) -> None:
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    spec = spec_from_dict({
        "name": "tiny_ray", "seeds": [0], "out": str(tmp_path / "sweep"),
        "base": {"epochs": 1, "episodes_per_epoch": 24, "updates_per_cycle": 2, "eval_episodes_per_goal": 0},
        "conditions": [{"name": "none", "imagination": "none"}, {"name": "cgh", "imagination": "cgh"}],
    })
    result = run_sweep(spec, num_cpus=2)
    assert result.engine == "ray"
    assert [o.status for o in result.outcomes] == ["trained", "trained"], [o.error for o in result.outcomes]
    assert all(trial_state(t) is TrialState.DONE for t in spec.trials())
    assert all(o.epochs_done == 1 and o.last["episodes"] == 24 for o in result.outcomes)
    assert (spec.out / "_ray" / "tiny_ray").is_dir()  # Tune's bookkeeping stays inside the sweep directory
    again = run_sweep(spec, num_cpus=2)  # everything finished: nothing is launched
    assert [o.status for o in again.outcomes] == ["skipped", "skipped"]
