"""The imagination study's report (``scripts/imagination_study_report.py``) on run directories written by hand in the
sweep's layout: the summary of finished trials only, the targets' verdicts on known numbers, the adaptation cache,
the figure, the stored copies under ``trials/`` (re-aggregated without the run directories, from the caches); and
the real Grow-plant probe through the script's cache on one tiny trained run."""

from __future__ import annotations

import json
import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from scipy import stats
from script_loader import load_script

from imagine_phys.experiments import probes
from imagine_phys.experiments.reports import SR_METRICS
from imagine_phys.experiments.runs import load_run
from imagine_phys.experiments.sweep_spec import SweepError, SweepSpec, _write_marker, load_spec
from imagine_phys.training.config import TrainConfig
from imagine_phys.training.runner import train

report = load_script("imagination_study_report")

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "configs" / "sweeps" / "imagination_kinematic.toml"

#: Final values per finished trial (seeds 0-2): CGH meets every bar, never is the reference.
PASSING = {
    "never": {"sr_train": [0.85, 0.88, 0.86], "sr_test": [0.40, 0.45, 0.42], "sr_type5": [0.30, 0.35, 0.40]},
    "cgh": {"sr_train": [0.92, 0.95, 0.93], "sr_test": [0.60, 0.65, 0.62], "sr_type5": [0.60, 0.70, 0.65]},
}
#: (water, food) per trial of the fake probe.
PROBE = {"never-s0": (0.5, 0.5), "never-s1": (0.4, 0.5), "never-s2": (0.5, 0.4),
         "cgh-s0": (0.8, 0.2), "cgh-s1": (0.9, 0.1), "cgh-s2": (0.7, 0.3)}


def write_trial(spec: SweepSpec, name: str, finals: dict[str, float], *, epochs: int | None = None,
                finished: bool = True) -> Path:
    """One trial's run directory as the sweep leaves it: its config, ``epochs`` metric rows (all by default) rising
    linearly to ``finals``, and its ``sweep_trial.json``."""
    trial = next(t for t in spec.trials() if t.name == name)
    trial.run_dir.mkdir(parents=True)
    (trial.run_dir / "config.json").write_text(json.dumps(trial.config.to_dict()))
    total = trial.config.loop.epochs
    done = total if epochs is None else epochs
    per_epoch = trial.config.loop.episodes_per_epoch
    rows = []
    for e in range(done):
        frac = (e + 1) / total
        sr = {m: frac * finals.get(m, 0.5) for m in report.SR_METRICS}
        rows.append({"epoch": e + 1, "episodes": per_epoch * (e + 1), **sr, "reward_f1": frac, "known_train": 10 + e,
                     "imagined": 0 if trial.condition == "never" else 3 * e, "imagined_test": e, "seconds": 60.0})
    (trial.run_dir / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    _write_marker(trial, finished=finished, epochs=total)
    return trial.run_dir


@pytest.fixture
def spec(tmp_path: Path) -> SweepSpec:
    """The study's sweep with seeds 0-2 of both conditions finished on ``PASSING``, seed 3 in progress (cgh: 5 of 40
    epochs; never: every epoch logged but not yet marked finished), seed 4 not started."""
    spec = load_spec(SWEEP, out=tmp_path / "runs")
    for condition, metrics in PASSING.items():
        for seed in range(3):
            write_trial(spec, f"{condition}-s{seed}", {m: v[seed] for m, v in metrics.items()})
    write_trial(spec, "cgh-s3", {"sr_train": 0.0, "sr_test": 0.0, "sr_type5": 0.0}, epochs=5, finished=False)
    write_trial(spec, "never-s3", {"sr_train": 0.0, "sr_test": 0.0, "sr_type5": 0.0}, finished=False)
    return spec


@dataclass
class FakeProbe:
    """Stands in for ``probes.adaptation``: (water, food) per trial from ``numbers``, and the trials it probed."""

    numbers: dict[str, tuple[float, float]]
    calls: list[str] = field(default_factory=list)

    def __call__(self, run_dir: Path, *, episodes_per_goal: int = 5, seed: int = 0,
                 backend: str | None = None) -> dict[str, float]:
        self.calls.append(Path(run_dir).name)
        water, food = self.numbers[Path(run_dir).name]
        return {"water": water, "food": food, "episodes": 12.0 * episodes_per_goal, "sr_type5": water}


def last_row_evaluation(run_dir: Path, *, episodes_per_goal: int = 5, seed: int = 0,
                        backend: str | None = None) -> dict[str, float]:
    """Stands in for ``probes.final_evaluation``: the run's last logged SRs (so targets match the metrics), and the
    train SR split over the predicates as Go 1.0 and Grasp and Grow each 0.1 either side of it."""
    rows = [json.loads(line) for line in (Path(run_dir) / "metrics.jsonl").read_text().splitlines()]
    values = {m: float(rows[-1][m]) for m in SR_METRICS}
    return {**values, "sr_go": 1.0, "sr_grasp": values["sr_train"] + 0.1, "sr_grow": values["sr_train"] - 0.1}


@pytest.fixture
def probe(monkeypatch: pytest.MonkeyPatch) -> FakeProbe:
    fake = FakeProbe(dict(PROBE))
    monkeypatch.setattr(probes, "adaptation", fake)
    monkeypatch.setattr(probes, "final_evaluation", last_row_evaluation)
    return fake


def add_checkpoints(spec: SweepSpec) -> None:
    """An empty ``checkpoint.pt`` in every run directory: the fake probe never opens it."""
    for path in spec.out.iterdir():
        (path / "checkpoint.pt").write_bytes(b"")


# ---------------------------------------------------------------------------------------------- targets
def values_of(table: dict[str, dict[str, list[float]]]) -> dict[str, dict[str, list[float]]]:
    return {c: dict(v) for c, v in table.items()}


def test_targets_pass_on_a_passing_set() -> None:
    adapt = report.adaptation_values({c: [{"water": w, "food": f, "sr_type5": w} for n, (w, f) in PROBE.items()
                                          if n.startswith(c)] for c in ("never", "cgh")})
    targets = {t.name: t for t in report.evaluate_targets(values_of(PASSING), adapt)}
    assert [t.verdict for t in targets.values()] == ["pass"] * 4
    assert targets["sr_train"].value == pytest.approx(0.9333333)
    gain = targets["sr_test_gain"]
    assert gain.value == pytest.approx(0.62333333 - 0.42333333)
    expected = stats.ttest_ind(PASSING["cgh"]["sr_test"], PASSING["never"]["sr_test"], equal_var=False)
    assert gain.stats["p"] == pytest.approx(expected.pvalue) and expected.pvalue < 0.05
    assert targets["sr_type5"].value == pytest.approx(0.65)
    # water − food: cgh 0.6, 0.8, 0.4 (mean 0.6); never 0, -0.1, 0.1 (mean 0)
    assert targets["water_preference"].value == pytest.approx(0.6)


def test_the_sr_train_bar_is_the_backends(tmp_path: Path) -> None:
    physics = load_spec(ROOT / "configs" / "sweeps" / "imagination_physics.toml", out=tmp_path)
    assert report.sr_train_bar(load_spec(SWEEP, out=tmp_path)) == 0.9 and report.sr_train_bar(physics) == 0.85
    values = {"never": {"sr_train": [0.8, 0.8]}, "cgh": {"sr_train": [0.86, 0.87]}}
    (kinematic, on_physics) = (report.evaluate_targets(values, {}, sr_train_min=bar)[0] for bar in (0.9, 0.85))
    assert (kinematic.verdict, on_physics.verdict) == ("fail", "pass")
    assert on_physics.description == "cgh SR train ≥ 0.85"


def test_targets_fail_on_a_failing_set() -> None:
    values = {"never": {"sr_train": [0.9, 0.9], "sr_test": [0.50, 0.52], "sr_type5": [0.4, 0.5]},
              "cgh": {"sr_train": [0.85, 0.9], "sr_test": [0.55, 0.57], "sr_type5": [0.5, 0.5]}}
    adapt = {"never": {"water_minus_food": [0.2, 0.1]}, "cgh": {"water_minus_food": [0.0, 0.1]}}
    targets = {t.name: t for t in report.evaluate_targets(values, adapt)}
    assert {n: t.verdict for n, t in targets.items()} == {
        "sr_train": "fail", "sr_test_gain": "fail", "sr_type5": "fail", "water_preference": "fail"}
    assert targets["sr_train"].value == pytest.approx(0.875)
    assert targets["sr_test_gain"].value == pytest.approx(0.05)
    assert targets["sr_type5"].value == pytest.approx(0.5)  # the bar is strict: 0.5 is guessing
    assert targets["water_preference"].value == pytest.approx(-0.1)


def test_gain_bar_needs_a_significant_welch_test() -> None:
    large_but_noisy = {"never": {"sr_test": [0.1, 0.6]}, "cgh": {"sr_test": [0.3, 0.9]}}
    gain = report.evaluate_targets(large_but_noisy, {})[1]
    assert gain.value == pytest.approx(0.25) and gain.stats["p"] > 0.05 and gain.verdict == "fail"
    at_the_bar = {"never": {"sr_test": [0.50, 0.51, 0.52]}, "cgh": {"sr_test": [0.60, 0.61, 0.62]}}
    assert report.evaluate_targets(at_the_bar, {})[1].verdict == "pass"  # 0.0999… meets 0.10


def test_one_seed_a_side_gives_n_a_not_a_crash() -> None:
    values = {"never": {"sr_train": [0.5], "sr_test": [0.3], "sr_type5": [0.2]},
              "cgh": {"sr_train": [0.95], "sr_test": [0.6], "sr_type5": [0.7]}}
    targets = {t.name: t for t in report.evaluate_targets(values, {"cgh": {"water_minus_food": [0.3]}})}
    gain = targets["sr_test_gain"]
    assert gain.value == pytest.approx(0.3) and gain.passed is None and gain.stats["p"] is None
    assert "n/a" in gain.detail
    assert targets["sr_train"].verdict == "pass" and targets["sr_type5"].verdict == "pass"
    assert targets["water_preference"].verdict == "n/a"  # never was not probed
    assert [t.verdict for t in report.evaluate_targets({}, {})] == ["n/a"] * 4


# ---------------------------------------------------------------------------------------------- the report
def test_report_aggregates_finished_trials_only(spec: SweepSpec, tmp_path: Path, probe: FakeProbe) -> None:
    add_checkpoints(spec)
    out = tmp_path / "report"
    data = report.build_report(spec, out)
    assert data["trials"] == {"finished": ["never-s0", "cgh-s0", "never-s1", "cgh-s1", "never-s2", "cgh-s2"],
                              "in_progress": ["never-s3", "cgh-s3"], "not_started": ["never-s4", "cgh-s4"],
                              "from_stored": []}
    saved = json.loads((out / "summary.json").read_text())
    assert set(saved) >= {"title", "budget", "reference", "table", "targets", "adaptation"}
    assert saved["reference"] == "never"
    table = {row["condition"]: row["values"] for row in saved["table"]}
    for condition, metrics in PASSING.items():
        for metric, expected in metrics.items():
            assert table[condition][metric] == pytest.approx(expected)  # seeds 0-2; seed 3 left out
        assert table[condition]["sr_type1"] == pytest.approx([0.5] * 3)
    assert {n: t["verdict"] for n, t in saved["targets"].items()} == {
        "sr_train": "pass", "sr_test_gain": "pass", "sr_type5": "pass", "water_preference": "pass"}
    cgh = saved["adaptation"]["conditions"]["cgh"]
    assert cgh["trials"] == ["cgh-s0", "cgh-s1", "cgh-s2"]
    assert cgh["water"]["values"] == pytest.approx([0.8, 0.9, 0.7])
    assert cgh["water_minus_food"]["mean"] == pytest.approx(0.6)
    assert cgh["water_minus_food"]["sem"] == pytest.approx(0.2 / 3**0.5)  # std 0.2 over 3 trials
    assert sorted(probe.calls) == sorted(PROBE)  # finished trials only
    assert saved["imagination_onset_episodes"] == 1800  # epoch 3 (0-based) × 600 episodes
    text = (out / "summary.md").read_text()
    assert "## Study targets" in text and "| pass |" in text and "| fail |" not in text
    assert "`cgh-s3`: in progress (5/40 epochs)" in text and "`never-s3`: in progress (40/40 epochs)" in text
    assert "`cgh-s4`: not started" in text and "![SR by type](sr_by_type.png)" in text
    png = (out / "sr_by_type.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", png[16:24])
    assert width > 2 * height  # 7 panels on 4 columns: two rows of four


def test_failing_numbers_fail_in_the_report(spec: SweepSpec, tmp_path: Path, probe: FakeProbe) -> None:
    for seed in range(3):  # cgh no better than never: its trials rewritten with never's numbers
        shutil.rmtree(spec.out / f"cgh-s{seed}")
        write_trial(spec, f"cgh-s{seed}", {m: v[seed] for m, v in PASSING["never"].items()})
        probe.numbers[f"cgh-s{seed}"] = PROBE[f"never-s{seed}"]
    add_checkpoints(spec)
    data = report.build_report(spec, tmp_path / "report")
    assert {n: t["verdict"] for n, t in data["targets"].items()} == {
        "sr_train": "fail", "sr_test_gain": "fail", "sr_type5": "fail", "water_preference": "fail"}
    assert data["targets"]["sr_test_gain"]["value"] == pytest.approx(0.0)
    assert data["targets"]["water_preference"]["value"] == pytest.approx(0.0)


def test_rerun_probes_only_new_trials(spec: SweepSpec, tmp_path: Path, probe: FakeProbe) -> None:
    add_checkpoints(spec)
    out = tmp_path / "report"
    report.build_report(spec, out)
    assert len(probe.calls) == 6
    cached = json.loads((out / "adaptation" / "cgh-s1.json").read_text())
    assert cached == {"trial": "cgh-s1", "condition": "cgh", "epochs": 40, "episodes_per_goal": 5, "seed": 0,
                      "result": {"water": 0.9, "food": 0.1, "episodes": 60.0, "sr_type5": 0.9}}
    first = json.loads((out / "summary.json").read_text())["adaptation"]
    shutil.rmtree(spec.out / "cgh-s3")  # seed 3 of cgh finishes
    write_trial(spec, "cgh-s3", {"sr_train": 0.9, "sr_test": 0.6, "sr_type5": 0.6})
    (spec.out / "cgh-s3" / "checkpoint.pt").write_bytes(b"")
    probe.numbers["cgh-s3"] = (0.6, 0.4)
    report.build_report(spec, out)
    assert probe.calls[6:] == ["cgh-s3"]  # the six probed before come from the cache
    second = json.loads((out / "summary.json").read_text())["adaptation"]
    assert second["conditions"]["never"] == first["conditions"]["never"]
    assert second["conditions"]["cgh"]["trials"] == ["cgh-s0", "cgh-s1", "cgh-s2", "cgh-s3"]
    report.build_report(spec, out, episodes_per_goal=2)  # another probe budget: every trial again
    assert len(probe.calls) == 7 + 7


def test_main_prints_the_table_and_exits_0(spec: SweepSpec, tmp_path: Path, probe: FakeProbe,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    add_checkpoints(spec)
    out = tmp_path / "report"
    assert report.main(["--sweep", str(SWEEP), "--runs", str(spec.out), "--report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| cgh | 3 | 0.93 ± 0.01 | 0.62 ± 0.01 | 0.65 ± 0.03 | 0.60 ± 0.12 |" in printed
    assert printed.count("pass  ") == 4 and "6 finished, 2 in progress, 2 not started" in printed
    assert (out / "summary.md").exists() and len(probe.calls) == 6
    assert report.main(["--sweep", str(tmp_path / "missing.toml")]) == 2


def test_no_adaptation_and_no_finished_trial(tmp_path: Path, probe: FakeProbe) -> None:
    spec = load_spec(SWEEP, out=tmp_path / "runs")
    write_trial(spec, "cgh-s0", {"sr_test": 0.3}, epochs=2, finished=False)
    data = report.build_report(spec, tmp_path / "report", adaptation=False)
    assert data["table"] == [] and data["trials"]["in_progress"] == ["cgh-s0"] and not probe.calls
    assert [t["verdict"] for t in data["targets"].values()] == ["n/a"] * 4
    assert (tmp_path / "report" / "sr_by_type.png").stat().st_size > 0
    assert "Not probed" in (tmp_path / "report" / "summary.md").read_text()


def test_report_defaults_to_the_specs_results(tmp_path: Path, probe: FakeProbe) -> None:
    """Without --report, the report goes to the spec's ``results`` (another study's spec writes its own report)."""
    text = (ROOT / "configs" / "sweeps" / "imagination_kinematic_restarts.toml").read_text()
    other = tmp_path / "other.toml"
    other.write_text(text.replace('results = "docs/results/imagination_study/kinematic_restarts"',
                                  f'results = "{tmp_path / "other_results"}"'))
    spec = load_spec(other, out=tmp_path / "runs")
    reward_train = spec.base_config().reward_train
    assert reward_train.restarts == 2 and not reward_train.restart_encoder and spec.trials()[0].name == "never-s3"
    write_trial(spec, "cgh-s3", {"sr_test": 0.3}, epochs=2, finished=False)
    assert report.main(["--sweep", str(other), "--runs", str(spec.out), "--no-adaptation"]) == 0
    assert (tmp_path / "other_results" / "summary.json").exists()


# ---------------------------------------------------------------------------------------------- the real probe
def test_real_probe_through_the_scripts_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run_dir = tmp_path / "cgh-s0"
    config = TrainConfig().with_overrides(epochs=1, episodes_per_epoch=24, updates_per_cycle=2,
                                          eval_episodes_per_goal=0)
    train(config, run_dir, show_progress=False)
    run = load_run(run_dir)
    cache = tmp_path / "adaptation"
    result = report.probe_trial(run, cache, episodes_per_goal=1, seed=0)  # probes.adaptation on the checkpoint
    assert set(result) == {"water", "food", "episodes", "sr_type5"}
    assert all(0.0 <= result[k] <= 1.0 for k in ("water", "food", "sr_type5"))
    assert json.loads((cache / "cgh-s0.json").read_text())["result"] == result

    def never(*args: Any, **kwargs: Any) -> dict[str, float]:
        raise AssertionError("probed again despite the cache")

    monkeypatch.setattr(probes, "adaptation", never)
    assert report.probe_trial(run, cache, episodes_per_goal=1, seed=0) == result
    final = report.probe_trial(run, tmp_path / "final", episodes_per_goal=1, seed=0,
                               probe=probes.final_evaluation)  # the real final evaluation on the checkpoint
    assert set(SR_METRICS) <= set(final) and all(0.0 <= final[m] <= 1.0 for m in SR_METRICS)


def test_targets_are_judged_on_the_final_evaluation(spec: SweepSpec, tmp_path: Path, probe: FakeProbe,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    add_checkpoints(spec)

    def weak(run_dir: Path, **kwargs: Any) -> dict[str, float]:
        return {**last_row_evaluation(run_dir), "sr_train": 0.2}  # the final checkpoint masters nothing

    monkeypatch.setattr(probes, "final_evaluation", weak)
    data = report.build_report(spec, tmp_path / "report")
    assert data["targets"]["sr_train"]["verdict"] == "fail"
    assert data["final_evaluation"]["conditions"]["cgh"]["sr_train"]["mean"] == pytest.approx(0.2)
    assert (tmp_path / "report" / "final_evaluation").is_dir()
    no_final = report.build_report(spec, tmp_path / "report2", final_episodes=0)
    assert no_final["targets"]["sr_train"]["verdict"] == "pass"  # the metrics' last rows meet it


# ---------------------------------------------------------------------------------------------- stored copies
def never_probed(*args: Any, **kwargs: Any) -> dict[str, float]:
    raise AssertionError("probed despite its cache (a stored trial has no checkpoint)")


def test_the_sweep_skips_what_the_default_report_stores() -> None:
    assert load_spec(SWEEP).results == report.REPORT  # the sweep's results are the report's directory


def test_finished_trials_are_stored_without_checkpoint(spec: SweepSpec, tmp_path: Path, probe: FakeProbe) -> None:
    add_checkpoints(spec)
    out = tmp_path / "report"
    report.build_report(spec, out)
    stored = out / "trials"
    assert sorted(p.name for p in stored.iterdir()) == sorted(PROBE)  # the finished trials only
    for trial in stored.iterdir():
        assert sorted(p.name for p in trial.iterdir()) == ["config.json", "metrics.jsonl", "sweep_trial.json"]
        for name in ("config.json", "metrics.jsonl", "sweep_trial.json"):
            assert (trial / name).read_bytes() == (spec.out / trial.name / name).read_bytes()


def test_report_reaggregates_stored_trials_from_their_caches(spec: SweepSpec, tmp_path: Path, probe: FakeProbe,
                                                             monkeypatch: pytest.MonkeyPatch,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    add_checkpoints(spec)
    out = tmp_path / "report"
    first = report.build_report(spec, out)
    shutil.rmtree(spec.out)  # the machine is replaced: only the committed report is left
    monkeypatch.setattr(probes, "adaptation", never_probed)
    monkeypatch.setattr(probes, "final_evaluation", never_probed)
    second = report.build_report(spec, out)
    assert second["trials"]["finished"] == first["trials"]["finished"]
    assert second["trials"]["from_stored"] == first["trials"]["finished"]
    assert second["trials"]["not_started"] == ["never-s3", "cgh-s3", "never-s4", "cgh-s4"]
    for key in ("table", "targets", "adaptation", "final_evaluation"):
        assert second[key] == first[key], key
    assert len(probe.calls) == 6  # the first report's only
    assert report.main(["--sweep", str(SWEEP), "--runs", str(spec.out), "--report", str(out)]) == 0
    assert "6 finished (6 from stored copies), 0 in progress, 4 not started" in capsys.readouterr().out


def test_stored_trial_without_cache_is_left_out_of_the_probes(spec: SweepSpec, tmp_path: Path, probe: FakeProbe,
                                                              monkeypatch: pytest.MonkeyPatch,
                                                              caplog: pytest.LogCaptureFixture) -> None:
    add_checkpoints(spec)
    out = tmp_path / "report"
    report.build_report(spec, out)
    shutil.rmtree(spec.out)
    (out / "adaptation" / "cgh-s0.json").unlink()
    (out / "final_evaluation" / "cgh-s0.json").unlink()
    monkeypatch.setattr(probes, "adaptation", never_probed)
    monkeypatch.setattr(probes, "final_evaluation", never_probed)
    with caplog.at_level("WARNING", logger="imagination_study_report"):
        data = report.build_report(spec, out)
    assert sum("cgh-s0: no checkpoint.pt and no cache" in r.getMessage() for r in caplog.records) == 2
    assert "cgh-s0" in data["trials"]["finished"]  # still aggregated from its metrics
    assert {row["condition"]: row["values"]["sr_test"] for row in data["table"]}["cgh"] == pytest.approx(
        PASSING["cgh"]["sr_test"])
    assert data["adaptation"]["conditions"]["cgh"]["trials"] == ["cgh-s1", "cgh-s2"]
    assert data["final_evaluation"]["conditions"]["cgh"]["sr_test"]["values"] == pytest.approx([0.65, 0.62])


def test_partial_run_dir_and_finished_stored_copy(spec: SweepSpec, tmp_path: Path, probe: FakeProbe) -> None:
    add_checkpoints(spec)
    out = tmp_path / "report"
    first = report.build_report(spec, out)
    stored_rows = (out / "trials" / "never-s0" / "metrics.jsonl").read_text()
    shutil.rmtree(spec.out / "never-s0")  # retrained from scratch elsewhere and cut short: its stored copy counts
    write_trial(spec, "never-s0", {"sr_test": 0.0}, epochs=5, finished=False)
    shutil.rmtree(spec.out / "cgh-s1")  # finished again here with other numbers: the run directory wins
    write_trial(spec, "cgh-s1", {"sr_train": 0.9, "sr_test": 0.7, "sr_type5": 0.6})
    data = report.build_report(spec, out)
    assert data["trials"]["finished"] == first["trials"]["finished"] and data["trials"]["from_stored"] == ["never-s0"]
    assert "never-s0" not in data["trials"]["in_progress"]
    assert (out / "trials" / "never-s0" / "metrics.jsonl").read_text() == stored_rows  # left as it was
    assert (out / "trials" / "cgh-s1" / "metrics.jsonl").read_bytes() == (
        spec.out / "cgh-s1" / "metrics.jsonl").read_bytes()  # replaced by the finished run directory's
    table = {row["condition"]: row["values"] for row in data["table"]}
    assert table["never"]["sr_test"] == pytest.approx(PASSING["never"]["sr_test"])
    assert table["cgh"]["sr_test"] == pytest.approx([0.60, 0.70, 0.62])
    assert len(probe.calls) == 6  # cached: same epochs, episodes per goal and seed


def test_stored_copy_of_another_config_is_refused(spec: SweepSpec, tmp_path: Path, probe: FakeProbe,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    add_checkpoints(spec)
    out = tmp_path / "report"
    report.build_report(spec, out)
    config_path = out / "trials" / "cgh-s0" / "config.json"
    config = json.loads(config_path.read_text())
    config["loop"]["noise_eps"] = 0.5
    config_path.write_text(json.dumps(config))
    report.build_report(spec, out)  # its run directory is finished: it wins, and its copy replaces the stored one
    assert json.loads(config_path.read_text())["loop"]["noise_eps"] != 0.5
    config_path.write_text(json.dumps(config))
    shutil.rmtree(spec.out / "cgh-s0")
    with pytest.raises(SweepError, match=r"trials/cgh-s0 .*loop\.noise_eps"):
        report.build_report(spec, out)
    assert report.main(["--sweep", str(SWEEP), "--runs", str(spec.out), "--report", str(out)]) == 2
    assert "another config" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- seed by seed
def test_paired_test_matches_scipy_and_counts_higher_seeds() -> None:
    from imagine_phys.experiments.aggregate import paired

    a, b = [0.46, 0.34, 0.50, 0.20], [0.36, 0.24, 0.45, 0.30]
    r = paired(a, b)
    expected = stats.ttest_rel(a, b)
    assert r.p == pytest.approx(expected.pvalue) and r.t == pytest.approx(expected.statistic)
    assert r.higher == 3 and r.n == 4 and r.mean_diff == pytest.approx(0.0375)
    assert not paired([0.5], [0.4]).defined and paired([0.5], [0.4]).mean_diff == pytest.approx(0.1)
    assert paired([0.5, float("nan")], [0.4, 0.3]).n == 1  # a pair with a missing value is dropped
    with pytest.raises(ValueError, match="equal lengths"):
        paired([0.5, 0.4], [0.4])


def test_report_pairs_the_conditions_by_seed(spec: SweepSpec, tmp_path: Path, probe: FakeProbe) -> None:
    add_checkpoints(spec)
    data = report.build_report(spec, tmp_path / "report")
    block = data["paired_by_seed"]
    assert block["seeds"] == [0, 1, 2]  # seeds 3 (unfinished) and 4 (not started) have no pair
    gains = [c - n for c, n in zip(PASSING["cgh"]["sr_test"], PASSING["never"]["sr_test"], strict=True)]
    sr_test = block["tests"]["sr_test"]
    assert sr_test["differences"] == pytest.approx(gains) and sr_test["higher"] == 3
    assert sr_test["p"] == pytest.approx(stats.ttest_rel(PASSING["cgh"]["sr_test"], PASSING["never"]["sr_test"]).pvalue)
    grasp = block["tests"]["sr_grasp"]  # the train SR's predicates are paired too
    assert grasp["differences"] == pytest.approx([c - n for c, n in zip(PASSING["cgh"]["sr_train"],
                                                                       PASSING["never"]["sr_train"], strict=True)])
    assert block["tests"]["sr_go"]["differences"] == pytest.approx([0.0, 0.0, 0.0])
    text = (tmp_path / "report" / "summary.md").read_text()
    assert "## Seed by seed" in text and "| Grasp |" in text and "| Grow |" in text


# ---------------------------------------------------------------------------------------------- power
def test_power_block_plans_seeds_from_the_sr_test_spread() -> None:
    from imagine_phys.experiments.aggregate import detectable_difference, pooled_std, seeds_needed

    values = {"never": {"sr_test": [0.36, 0.24, 0.64, 0.25]}, "cgh": {"sr_test": [0.46, 0.34, 0.53, 0.28]}}
    block = report.power_block(values, seeds=5)
    assert block is not None
    std = pooled_std(values["cgh"]["sr_test"], values["never"]["sr_test"])
    assert block["pooled_std"] == pytest.approx(std) and block["n"] == {"cgh": 4, "never": 4}
    assert set(block["detectable_gain"]) == {"4", "5"}  # the seeds finished and the sweep's
    assert block["detectable_gain"]["5"] == pytest.approx(detectable_difference(std, 5))
    assert block["detectable_gain"]["4"] > block["detectable_gain"]["5"] > report.SR_TEST_GAIN_MIN
    assert block["seeds_for_bar"] == seeds_needed(report.SR_TEST_GAIN_MIN, std) and block["seeds_for_bar"] > 5
    text = report.power_markdown(block)
    assert f"needs {block['seeds_for_bar']} seeds per condition" in text and "80%" in text
    # a side with one seed, or no spread at all, plans nothing
    assert report.power_block({"never": {"sr_test": [0.3]}, "cgh": {"sr_test": [0.4, 0.5]}}, seeds=5) is None
    assert report.power_block({"never": {"sr_test": [0.3, 0.3]}, "cgh": {"sr_test": [0.4, 0.4]}}, seeds=5) is None


def test_report_writes_the_power_block(spec: SweepSpec, tmp_path: Path, probe: FakeProbe) -> None:
    add_checkpoints(spec)
    data = report.build_report(spec, tmp_path / "report")
    power = data["power"]
    assert power["n"] == {"cgh": 3, "never": 3} and set(power["detectable_gain"]) == {"3", str(len(spec.seeds))}
    summary = tmp_path / "report" / "summary.md"
    assert f"needs {power['seeds_for_bar']} seeds per condition" in summary.read_text()
    assert json.loads((tmp_path / "report" / "summary.json").read_text())["power"] == power


def test_paired_block_leaves_out_a_metric_an_older_evaluation_lacks() -> None:
    from imagine_phys.experiments.runs import RunRecord

    def run(condition: str, seed: int) -> RunRecord:
        return RunRecord(Path(f"{condition}-s{seed}"), {"loop": {"seed": seed}}, [], condition)

    full = {m: 0.5 for m in report.PAIRED_METRICS}
    older = {m: 0.4 for m in report.PAIRED_METRICS if m != "sr_grasp"}  # cached before predicates were paired
    block = report.paired_block([(run("never", 0), full), (run("cgh", 0), older), (run("never", 1), full),
                                 (run("cgh", 1), full)])
    assert block["seeds"] == [0, 1] and "sr_grasp" not in block["tests"]
    assert block["tests"]["sr_train"]["differences"] == pytest.approx([-0.1, 0.0])


def test_report_compares_the_train_sr_at_matched_practice(spec: SweepSpec, tmp_path: Path, probe: FakeProbe) -> None:
    add_checkpoints(spec)
    data = report.build_report(spec, tmp_path / "report")
    block = data["practice"]
    assert block["imagined_goal_probability"] == 0.5
    (train,) = [m for m in block["metrics"] if m["metric"] == "sr_train"]
    assert train["seeds"] == [0, 1, 2] and train["treatment"] == pytest.approx(PASSING["cgh"]["sr_train"])
    onset = report.imagination_onset(spec)
    assert onset is not None
    assert train["matched_episodes"] == pytest.approx(onset + 0.5 * (train["episodes"] - onset))
    # the fake reference rises linearly to its final value, so at matched practice it sits at that share of it
    share = train["matched_episodes"] / train["episodes"]
    assert train["reference_matched"] == pytest.approx([share * v for v in PASSING["never"]["sr_train"]], rel=0.02)
    assert (tmp_path / "report" / report.PRACTICE_FIGURE).stat().st_size > 0
    assert "## SR at matched practice" in (tmp_path / "report" / "summary.md").read_text()
