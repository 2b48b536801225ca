"""Sweep specs, the trial grid, and resuming an interrupted sweep (sequential engine: no ray needed)."""

import json
from pathlib import Path

import pytest

from imagine_phys.experiments import sweep as sweep_module
from imagine_phys.experiments.runs import by_condition, find_runs, group_runs
from imagine_phys.experiments.sweep import run_sweep
from imagine_phys.experiments.sweep_spec import (
    SweepError,
    SweepSpec,
    TrialState,
    apply_overrides,
    check_run_dir,
    load_spec,
    run_trial,
    spec_from_dict,
    trial_state,
)
from imagine_phys.training.config import PRESETS
from imagine_phys.training.runner import train

TINY = {"epochs": 2, "episodes_per_epoch": 24, "updates_per_cycle": 2, "eval_episodes_per_goal": 0}
SPEC_TOML = """
name = "tiny"
preset = "quick"
seeds = [0, 1]

[base]
epochs = 2
episodes_per_epoch = 24
updates_per_cycle = 2
eval_episodes_per_goal = 0
reward_train = { max_epochs = 3 }

[[conditions]]
name = "none"
imagination = "none"

[[conditions]]
name = "cgh"
imagination = "cgh"
imagination_from_epoch = 1
architecture = "fa"
"""


def tiny_spec(out: Path, seeds: tuple[int, ...] = (0, 1)) -> SweepSpec:
    return spec_from_dict({"name": "tiny", "base": TINY, "seeds": list(seeds), "out": str(out), "conditions": [
        {"name": "none", "imagination": "none"}, {"name": "cgh", "imagination": "cgh", "imagination_from_epoch": 1}]})


def test_toml_spec_builds_the_grid(tmp_path: Path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(SPEC_TOML)
    spec = load_spec(path, out=tmp_path / "sweep")
    trials = spec.trials()
    # seed-major: a sweep cut short holds complete comparisons
    assert [t.name for t in trials] == ["none-s0", "cgh-s0", "none-s1", "cgh-s1"]
    assert [t.seed for t in trials] == [t.config.loop.seed for t in trials] == [0, 0, 1, 1]
    assert trials[0].run_dir == tmp_path / "sweep" / "none-s0"
    assert trials[0].config.loop.imagination == "none" and trials[0].config.loop.epochs == 2
    assert trials[1].config.loop.imagination_from_epoch == 1
    assert trials[1].config.ddpg.architecture.value == "fa" and trials[0].config.ddpg.architecture.value == "ma"
    assert trials[0].config.reward_train.max_epochs == 3
    assert trials[0].config.reward_train.patience == PRESETS["quick"].reward_train.patience  # preset kept
    assert spec.threads == 1


def test_bad_specs_are_refused() -> None:
    with pytest.raises(SweepError, match="unknown override"):
        apply_overrides(PRESETS["quick"], {"epoch": 3})
    with pytest.raises(SweepError, match="imagination"):
        apply_overrides(PRESETS["quick"], {"imagination": "dream"})
    with pytest.raises(SweepError, match="unknown sweep keys"):
        spec_from_dict({"conditions": [{"name": "a"}], "seed": [0]})
    with pytest.raises(SweepError, match="unique"):
        spec_from_dict({"conditions": [{"name": "a"}, {"name": "a"}]})
    with pytest.raises(SweepError, match="preset"):
        spec_from_dict({"preset": "huge", "conditions": [{"name": "a"}]})


def test_interrupted_sweep_resumes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = tiny_spec(tmp_path / "sweep")
    finished, interrupted, *_ = spec.trials()
    run_trial(finished)  # a trial that finished before the interruption
    assert trial_state(finished) is TrialState.DONE
    train(interrupted.config, interrupted.run_dir, show_progress=False, stop_after_epochs=1)  # killed after epoch 1
    assert trial_state(interrupted) is TrialState.PARTIAL
    before = (interrupted.run_dir / "metrics.jsonl").read_text().splitlines()
    finished_checkpoint = (finished.run_dir / "checkpoint.pt").stat().st_mtime_ns

    messages: list[str] = []
    monkeypatch.setattr(sweep_module, "ray_available", lambda: False)
    result = run_sweep(spec, notify=messages.append)

    assert result.engine == "sequential"
    assert any("ray is not installed" in m and "sequentially" in m for m in messages)
    assert [o.status for o in result.outcomes] == ["skipped", "resumed", "trained", "trained"]
    assert all(o.epochs_done == 2 for o in result.outcomes)
    assert (finished.run_dir / "checkpoint.pt").stat().st_mtime_ns == finished_checkpoint  # not retrained
    after = (interrupted.run_dir / "metrics.jsonl").read_text().splitlines()
    assert after[0] == before[0]  # epoch 1 kept, epoch 2 trained from the checkpoint
    assert [json.loads(line)["epoch"] for line in after] == [1, 2]
    assert all(trial_state(t) is TrialState.DONE for t in spec.trials())

    again = run_sweep(spec, sequential=True)
    assert [o.status for o in again.outcomes] == ["skipped"] * 4
    groups = group_runs(find_runs([spec.out]), by_condition())
    assert {k: len(v) for k, v in groups.items()} == {"none": 2, "cgh": 2}


def test_trial_killed_before_its_first_checkpoint_restarts(tmp_path: Path) -> None:
    spec = tiny_spec(tmp_path / "sweep", seeds=(0,))
    trial = spec.trials()[0]
    trial.run_dir.mkdir(parents=True)
    (trial.run_dir / "config.json").write_text(json.dumps(trial.config.to_dict()))
    (trial.run_dir / "metrics.jsonl").write_text(json.dumps({"epoch": 0, "stale": True}) + "\n")
    outcome = run_trial(trial)
    assert outcome.status == "resumed" and outcome.epochs_done == 2
    rows = [json.loads(line) for line in (trial.run_dir / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2] and "stale" not in rows[0]


def test_run_dir_of_another_config_is_an_error(tmp_path: Path) -> None:
    spec = tiny_spec(tmp_path / "sweep", seeds=(0,))
    trial = spec.trials()[0]
    trial.run_dir.mkdir(parents=True)
    other = trial.config.with_overrides(noise_eps=0.5)
    (trial.run_dir / "config.json").write_text(json.dumps(other.to_dict()))
    with pytest.raises(SweepError, match=r"loop\.noise_eps"):
        run_sweep(spec, sequential=True)
    longer = trial.config.with_overrides(epochs=9)  # epochs may change: that continues a run
    (trial.run_dir / "config.json").write_text(json.dumps(longer.to_dict()))
    check_run_dir(trial)


def test_sweep_command_runs_and_reports(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from imagine_phys.cli import main

    path = tmp_path / "tiny.toml"
    path.write_text(SPEC_TOML.replace("seeds = [0, 1]", "seeds = [0]").replace("epochs = 2", "epochs = 1"))
    out = tmp_path / "sweep"
    assert main(["sweep", str(path), "--out", str(out), "--dry-run"]) == 0
    assert "none-s0" in capsys.readouterr().out and not out.exists()
    assert main(["sweep", str(path), "--out", str(out), "--sequential", "--report", str(tmp_path / "r")]) == 0
    printed = capsys.readouterr().out
    assert "none-s0" in printed and "trained" in printed and "| cgh | 1 |" in printed
    assert (tmp_path / "r" / "summary.md").exists() and (out / "sweep.json").exists()
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2


@pytest.mark.parametrize("path", sorted(Path(__file__).parents[1].glob("configs/sweeps/*.toml")), ids=lambda p: p.stem)
def test_shipped_sweep_specs_build(path: Path) -> None:
    spec = load_spec(path)
    trials = spec.trials()
    assert len(trials) == len(spec.conditions) * len(spec.seeds) >= 4
    assert spec.name == path.stem and all(t.run_dir.parent == spec.out for t in trials)
