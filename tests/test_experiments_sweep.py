"""Sweep specs, the trial grid, and resuming an interrupted sweep (sequential engine: no ray needed); trials finished
in a results directory's stored copies (``results/trials/<trial>/``) are not run again."""

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from imagine_phys.experiments import sweep as sweep_module
from imagine_phys.experiments import sweep_ray
from imagine_phys.experiments.runs import by_condition, find_runs, group_runs
from imagine_phys.experiments.sweep import run_sweep
from imagine_phys.experiments.sweep_report import write_sweep_report
from imagine_phys.experiments.sweep_spec import (
    STORED_FILES,
    SweepError,
    SweepSpec,
    Trial,
    TrialState,
    apply_overrides,
    check_run_dir,
    check_trial,
    finished_dir,
    is_stored,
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


#: ``tiny_spec`` with seed 0 as TOML, its results directory relative to the working directory.
TINY_TOML = """
name = "tiny"
out = "runs"
results = "results"
seeds = [0]

[base]
epochs = 2
episodes_per_epoch = 24
updates_per_cycle = 2
eval_episodes_per_goal = 0

[[conditions]]
name = "none"
imagination = "none"

[[conditions]]
name = "cgh"
imagination = "cgh"
imagination_from_epoch = 1
"""


def tiny_spec(out: Path, seeds: tuple[int, ...] = (0, 1), results: Path | None = None) -> SweepSpec:
    return spec_from_dict({"name": "tiny", "base": TINY, "seeds": list(seeds), "out": str(out), "conditions": [
        {"name": "none", "imagination": "none"}, {"name": "cgh", "imagination": "cgh", "imagination_from_epoch": 1}]},
        results=results)


def fake_run(directory: Path | None, trial: Trial, *, epochs: int, finished: bool,
             config: dict[str, Any] | None = None) -> Path:
    """A run's small files written by hand (into a run directory or a stored copy): its config, ``epochs`` metric
    rows and its sweep marker."""
    assert directory is not None
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "config.json").write_text(json.dumps(config or trial.config.to_dict()))
    rows = [{"epoch": e + 1, "episodes": 24 * (e + 1), "sr_train": 0.1 * (e + 1), "sr_test": 0.05 * (e + 1)}
            for e in range(epochs)]
    (directory / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    marker = {"name": trial.name, "condition": trial.condition, "seed": trial.seed, "finished": finished,
              "epochs": trial.config.loop.epochs}
    (directory / "sweep_trial.json").write_text(json.dumps(marker))
    return directory


def store(trial: Trial) -> Path:
    """Copy a trial's small files from its run directory into its stored copy, as the study report does."""
    assert trial.stored is not None
    trial.stored.mkdir(parents=True)
    for name in STORED_FILES:
        (trial.stored / name).write_bytes((trial.run_dir / name).read_bytes())
    return trial.stored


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

    report = tmp_path / "report"
    write_sweep_report(spec, report)
    assert "engine: sequential," in (report / "summary.md").read_text()
    (spec.out / "sweep.json").unlink()  # the run directories are gone: the report's copy still knows the engine
    write_sweep_report(spec, report)
    assert "engine: sequential," in (report / "summary.md").read_text()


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


# ---------------------------------------------------------------------------------------------- stored results
def test_results_key_and_its_overrides(tmp_path: Path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_TOML)
    spec = load_spec(path)
    assert spec.results == Path("results") and spec.out == Path("runs")  # relative to the working directory
    assert [t.stored for t in spec.trials()] == [Path("results/trials/none-s0"), Path("results/trials/cgh-s0")]
    assert load_spec(path, results=tmp_path / "r").trials()[0].stored == tmp_path / "r" / "trials" / "none-s0"
    assert tiny_spec(tmp_path).results is None and tiny_spec(tmp_path).trials()[0].stored is None


def test_stored_copy_counts_only_when_finished(tmp_path: Path) -> None:
    spec = tiny_spec(tmp_path / "runs", seeds=(0,), results=tmp_path / "results")
    trial = spec.trials()[0]
    assert trial.stored == tmp_path / "results" / "trials" / "none-s0"
    fake_run(trial.stored, trial, epochs=1, finished=True)  # marked finished, its last epoch missing
    assert trial_state(trial) is TrialState.NEW and not is_stored(trial)
    fake_run(trial.stored, trial, epochs=2, finished=False)
    assert trial_state(trial) is TrialState.NEW
    fake_run(trial.stored, trial, epochs=2, finished=True)
    assert trial_state(trial) is TrialState.DONE and is_stored(trial) and finished_dir(trial) == trial.stored
    longer = replace(trial, config=trial.config.with_overrides(epochs=3))  # epochs raised in the spec: train on
    assert trial_state(longer) is TrialState.NEW
    check_trial(longer)  # epochs may differ: not an error
    fake_run(trial.run_dir, trial, epochs=1, finished=False)  # a partly trained run directory: the copy counts
    assert trial_state(trial) is TrialState.DONE and is_stored(trial)
    fake_run(trial.run_dir, trial, epochs=2, finished=True)  # a finished run directory wins
    assert trial_state(trial) is TrialState.DONE and not is_stored(trial) and finished_dir(trial) == trial.run_dir


def test_finished_stored_trials_are_not_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    results = tmp_path / "results"
    first = tiny_spec(tmp_path / "machine1", seeds=(0,), results=results)
    none_s0, cgh_s0 = first.trials()
    run_trial(none_s0)  # trained on a machine since replaced: only its stored copy is left
    store(none_s0)
    fake_run(cgh_s0.stored, cgh_s0, epochs=2, finished=True)
    spec = replace(first, out=tmp_path / "machine2")
    none_s0, cgh_s0 = spec.trials()
    assert trial_state(none_s0) is trial_state(cgh_s0) is TrialState.DONE

    messages: list[str] = []
    result = run_sweep(spec, sequential=True, notify=messages.append)
    assert [o.status for o in result.outcomes] == ["skipped", "skipped"] and all(o.stored for o in result.outcomes)
    assert [o.run_dir for o in result.outcomes] == [str(none_s0.stored), str(cgh_s0.stored)]
    assert [o.epochs_done for o in result.outcomes] == [2, 2]
    assert result.outcomes[1].last == {"epoch": 2, "episodes": 48, "sr_train": 0.2, "sr_test": 0.1}
    assert "2 finished, 2 of them in the stored results" in messages[0]
    assert sorted(p.name for p in spec.out.iterdir()) == ["sweep.json"]  # nothing trained

    summary = tmp_path / "report"
    write_sweep_report(spec, summary)  # the sweep's own summary counts the stored trials
    table = json.loads((summary / "summary.json").read_text())["table"]
    values = {row["condition"]: row["values"] for row in table}
    assert list(values) == ["none", "cgh"] and values["cgh"]["sr_test"] == [pytest.approx(0.1)]
    last = json.loads((none_s0.stored / "metrics.jsonl").read_text().splitlines()[-1])
    assert values["none"]["known_train"] == [last["known_train"]]

    train(none_s0.config, none_s0.run_dir, show_progress=False, stop_after_epochs=1)  # partly trained here
    assert trial_state(none_s0) is TrialState.DONE and is_stored(none_s0)
    again = run_sweep(spec, sequential=True)
    assert again.outcomes[0].status == "skipped" and again.outcomes[0].stored
    assert len((none_s0.run_dir / "metrics.jsonl").read_text().splitlines()) == 1  # not resumed

    launched: list[list[str]] = []

    def fake_ray(spec: SweepSpec, trials: list[Trial], *args: Any, **kwargs: Any) -> list[Any]:
        launched.append([t.name for t in trials])
        return []

    monkeypatch.setattr(sweep_module, "ray_available", lambda: True)
    monkeypatch.setattr(sweep_ray, "run_on_ray", fake_ray)
    on_ray = run_sweep(spec)
    assert on_ray.engine == "ray" and launched == [[]]
    assert [(o.status, o.stored) for o in on_ray.outcomes] == [("skipped", True), ("skipped", True)]


def test_stored_copy_of_another_config_is_an_error(tmp_path: Path) -> None:
    spec = tiny_spec(tmp_path / "runs", seeds=(0,), results=tmp_path / "results")
    trial = spec.trials()[0]
    other = trial.config.with_overrides(noise_eps=0.5).to_dict()
    fake_run(trial.stored, trial, epochs=2, finished=True, config=other)
    with pytest.raises(SweepError, match=r"loop\.noise_eps") as err:
        run_sweep(spec, sequential=True)
    assert str(trial.stored) in str(err.value) and str(trial.run_dir) in str(err.value)
    with pytest.raises(SweepError, match="another config"):
        trial_state(trial)  # not counted as finished either
    assert not spec.out.exists()


def test_dry_run_lists_stored_results(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    from imagine_phys.cli import main

    monkeypatch.chdir(tmp_path)
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_TOML)
    none_s0, cgh_s0 = load_spec(path).trials()
    fake_run(tmp_path / "results" / "trials" / "none-s0", none_s0, epochs=2, finished=True)
    assert main(["sweep", str(path), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[1:] == ["done", "(stored", "results)", "results/trials/none-s0"]
    assert lines[1].split()[1:] == ["new", "runs/cgh-s0"]
    # --results names another directory: nothing stored there
    assert main(["sweep", str(path), "--dry-run", "--results", str(tmp_path / "elsewhere")]) == 0
    assert capsys.readouterr().out.splitlines()[0].split()[1:] == ["new", "runs/none-s0"]
    other = cgh_s0.config.with_overrides(noise_eps=0.5).to_dict()
    fake_run(tmp_path / "results" / "trials" / "cgh-s0", cgh_s0, epochs=2, finished=True, config=other)
    assert main(["sweep", str(path), "--dry-run"]) == 2
    assert "results/trials/cgh-s0" in capsys.readouterr().err


def test_a_speed_only_setting_is_not_another_config(tmp_path: Path) -> None:
    """A run stored with the judgement cache on resumes in a sweep whose trials have it off (same batches)."""
    from dataclasses import replace

    spec = tiny_spec(tmp_path / "runs", seeds=(0,), results=tmp_path / "results")
    trial = spec.trials()[0]
    cached = replace(trial.config, her=replace(trial.config.her, cache_judgements=True)).to_dict()
    fake_run(trial.stored, trial, epochs=2, finished=True, config=cached)
    assert trial_state(trial) is TrialState.DONE
    slower = replace(trial.config, her=replace(trial.config.her, n_candidates=7)).to_dict()
    fake_run(trial.stored, trial, epochs=2, finished=True, config=slower)
    with pytest.raises(SweepError, match="another config"):
        trial_state(trial)  # a setting that changes results still counts
