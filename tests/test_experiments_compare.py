"""The backend comparison: behaviour counters, the transfer matrix, and a tiny end-to-end run with its report."""

import json
from pathlib import Path

import numpy as np
import pytest

from grammar.split import make_split
from imagine_phys.envs.observation import POS_SLICE, object_offset
from imagine_phys.experiments.behaviour import EpisodeTrace, summarize_trace, trace_episodes
from imagine_phys.experiments.compare import (
    CompareSpec,
    collect,
    learning_speed,
    milestones,
    train_all,
    transfer,
    transfer_matrix,
)
from imagine_phys.experiments.compare_report import goal_gaps, learning_speed_markdown, write_comparison_report
from imagine_phys.experiments.sweep import run_sweep
from imagine_phys.experiments.sweep_spec import load_spec

GOALS = [g for g in make_split().train if g.startswith("Grasp")][:24]


def walk_to_object_0(obs: np.ndarray, goals: list[str]) -> np.ndarray:
    """Full speed at object 0, gripper open (never grasps: any motion of an object is a push)."""
    start = object_offset(0) + POS_SLICE.start
    direction = obs[:, start:start + 2] - obs[:, :2]
    direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-6)
    return np.concatenate([direction, -np.ones((len(obs), 1))], axis=1).astype(np.float32)


def test_kinematic_agent_passes_through_while_physics_pushes() -> None:
    kin = summarize_trace(trace_episodes(walk_to_object_0, GOALS, "kinematic", seed=3))
    phy = summarize_trace(trace_episodes(walk_to_object_0, GOALS, "physics", seed=3))
    assert kin.episodes == phy.episodes == len(GOALS)
    assert kin.push_rate == 0.0 and kin.pushed_distance == 0.0 and kin.blocked_fraction == 0.0
    assert kin.grasp_rate == 0.0 and np.isnan(kin.time_to_grasp)
    assert kin.grow_rate == 0.0 and np.isnan(kin.steps_to_grow)  # nothing held on kinematic: nothing grows
    assert phy.push_rate > 0.5 and phy.pushed_distance > 0.0


def test_closing_the_gripper_on_arrival_times_the_grasp() -> None:
    def grasp(obs: np.ndarray, goals: list[str]) -> np.ndarray:
        action = walk_to_object_0(obs, goals)
        action[:, 2] = 1.0
        return action

    stats = summarize_trace(trace_episodes(grasp, GOALS, "kinematic", seed=3))
    assert stats.grasp_rate == 1.0 and 1.0 <= stats.time_to_grasp <= 20.0


def test_steps_to_grow_average_over_the_episodes_that_grow() -> None:
    n = 4
    zeros = np.zeros(n, dtype=np.int64)
    trace = EpisodeTrace(tuple(GOALS[:n]), success=np.array([True, False, True, False]), push_steps=zeros,
                         pushed_distance=np.zeros(n), blocked_steps=zeros, moving_steps=zeros,
                         first_grasp=np.array([3, -1, 5, -1]), first_grow=np.array([10, -1, 20, 7]))
    stats = summarize_trace(trace)
    assert stats.grow_rate == 0.75 and stats.steps_to_grow == pytest.approx(37 / 3)
    assert stats.grasp_rate == 0.5 and stats.time_to_grasp == 4.0
    only = summarize_trace(trace, np.array([False, True, False, False]))
    assert only.grow_rate == 0.0 and np.isnan(only.steps_to_grow)


def cell(train: str, evaluate: str, seed: int, sr_test: float) -> dict:
    by_type = {f"type{i}": sr_test for i in range(1, 6)}
    return {"train_backend": train, "eval_backend": evaluate, "seed": seed,
            "eval": {"sr_train": 0.5, "sr_test": sr_test, "sr_by_type": by_type,
                     "sr_by_predicate": {"Go": 1.0, "Grasp": 0.5, "Grow": 0.0}}}


def test_transfer_matrix_aggregates_seeds_per_cell() -> None:
    cells = [cell("kinematic", "kinematic", 0, 0.4), cell("kinematic", "kinematic", 1, 0.6),
             cell("kinematic", "physics", 0, 0.1), cell("kinematic", "physics", 1, 0.3)]
    matrix = transfer_matrix(cells, ("kinematic", "physics"))
    mean, std = matrix.arrays("sr_test")
    assert mean[0, 0] == pytest.approx(0.5) and mean[0, 1] == pytest.approx(0.2)
    assert std[0, 0] == pytest.approx(np.sqrt(0.02))
    assert np.isnan(mean[1, 0]) and np.isnan(mean[1, 1])  # nothing trained on physics
    assert matrix.summaries["sr_grasp"][("kinematic", "physics")].mean == 0.5


def test_tiny_comparison_end_to_end(tmp_path: Path) -> None:
    spec = CompareSpec(overrides={"epochs": 1, "episodes_per_epoch": 24, "updates_per_cycle": 2,
                                  "eval_episodes_per_goal": 0}, seeds=(0,), out=tmp_path / "runs",
                       eval_episodes_per_goal=1, speed_arenas=8, speed_steps=800)
    result = train_all(spec, sequential=True)
    assert [o.status for o in result.outcomes] == ["trained", "trained"]
    comparison = collect(spec)
    assert len(comparison.cells) == 4
    assert {(c["train_backend"], c["eval_backend"]) for c in comparison.cells} == {
        (a, b) for a in ("kinematic", "physics") for b in ("kinematic", "physics")}
    assert set(comparison.speed) == {"kinematic", "physics"} and min(comparison.speed.values()) > 0
    report = write_comparison_report(comparison, tmp_path / "report")
    text = report.read_text()
    assert "physics → kinematic" in text and "episodes with a push" in text and "env-steps/s" in text
    for name in ("transfer_sr_test.png", "behaviour.png", "training_curves.png", "comparison.json"):
        assert (tmp_path / "report" / name).exists()
    messages: list[str] = []
    transfer(spec, notify=messages.append)
    assert not any(m.startswith("evaluating") for m in messages)  # evaluations are cached


TINY = ('preset = "quick"\nseeds = [0]\n[base]\nepochs = 1\nepisodes_per_epoch = 24\nupdates_per_cycle = 2\n'
        'eval_episodes_per_goal = 0\n')


def test_comparison_from_the_studies_trains_nothing_and_keeps_its_evaluations(tmp_path: Path) -> None:
    """The trained runs are one condition's finished trials of each backend's sweep; the evaluations, cached beside
    the report, still count once the checkpoints are gone; an unfinished trial is left out."""
    kinematic = tmp_path / "kinematic.toml"
    kinematic.write_text('name = "kin"\n' + TINY + '[[conditions]]\nname = "never"\nimagination = "none"\n'
                         '[[conditions]]\nname = "cgh"\nimagination = "cgh"\n')
    physics = tmp_path / "physics.toml"
    physics.write_text('name = "phy"\n' + TINY.replace("[base]\n", '[base]\nbackend = "physics"\n')
                       + '[[conditions]]\nname = "cgh"\nimagination = "cgh"\n')
    for path in (kinematic, physics):
        run_sweep(load_spec(path, out=tmp_path / path.stem), sequential=True)
    spec = CompareSpec(studies=((kinematic, tmp_path / "kinematic"), (physics, tmp_path / "physics")),
                       condition="cgh", cache=tmp_path / "report" / "eval", eval_episodes_per_goal=1)
    comparison = collect(spec, measure_speed=False)
    assert sorted((c["run"], c["eval_backend"]) for c in comparison.cells) == [
        ("kinematic-cgh-s0", "kinematic"), ("kinematic-cgh-s0", "physics"),
        ("physics-cgh-s0", "kinematic"), ("physics-cgh-s0", "physics")]
    assert {c["train_backend"] for c in comparison.cells} == {"kinematic", "physics"}
    assert [len(runs) for runs in comparison.training.values()] == [1, 1]
    text = write_comparison_report(comparison, tmp_path / "report").read_text()
    assert "finished `cgh` trials" in text and "Where each backend's agent fails" in text
    assert "steps to grow" in text and "## Learning speed" in text
    assert set(json.loads((tmp_path / "report" / "comparison.json").read_text())["learning_speed_episodes"]) == {
        "kinematic", "physics"}

    for checkpoint in tmp_path.glob("*/*/checkpoint.pt"):
        checkpoint.unlink()
    messages: list[str] = []
    again = collect(spec, measure_speed=False, notify=messages.append)
    assert len(again.cells) == 4 and not any(m.startswith("evaluating") for m in messages)

    (tmp_path / "physics" / "cgh-s0" / "sweep_trial.json").unlink()  # no longer finished
    messages.clear()
    partial = collect(spec, measure_speed=False, notify=messages.append)
    assert {c["train_backend"] for c in partial.cells} == {"kinematic"}
    assert any("phy/cgh-s0 is not finished" in m for m in messages)
    with pytest.raises(ValueError, match="no condition 'oracle'"):
        collect(CompareSpec(studies=spec.studies, condition="oracle"), measure_speed=False)


def test_goal_gaps_list_the_goals_each_backend_misses_most() -> None:
    goals = list(make_split().train[:3])

    def own(backend: str, seed: int, values: list[float]) -> dict:
        c = cell(backend, backend, seed, 0.0)
        c["eval"]["sr_per_goal"] = dict(zip(goals, values, strict=True))
        return c

    cells = [own("kinematic", 0, [1.0, 0.5, 0.0]), own("kinematic", 1, [1.0, 0.5, 0.0]),
             own("physics", 0, [0.0, 0.5, 1.0]), own("physics", 1, [0.2, 0.5, 0.6]),
             cell("kinematic", "physics", 0, 0.0)]  # transfer cells do not count
    rows = goal_gaps(cells, ("kinematic", "physics"), top=2)
    assert [(g, round(k - p, 2)) for g, _, k, p in rows] == [(goals[0], 0.9), (goals[2], -0.8)]
    assert all(kind == "train" for _, kind, _, _ in rows)


def test_learning_speed_times_each_milestone_and_counts_the_runs_that_never_reach_it() -> None:
    """Episodes to the first epoch at a milestone, per backend; a run that never gets there is NaN, left out of the
    mean and counted beside it, so a backend that stalls cannot look fast."""
    n_train = len(make_split().train)

    def run(f1: list[float], known: list[int], sr: list[float]) -> list[dict]:
        return [{"episodes": 600 * (i + 1), "reward_f1": a, "known_train": k, "sr_train": s, "sr_grow": s / 2}
                for i, (a, k, s) in enumerate(zip(f1, known, sr, strict=True))]

    fast = run([0.5, 0.95, 0.99], [150, n_train, n_train], [0.2, 0.6, 0.8])
    slow = run([0.5, 0.7, 0.92], [100, 150, n_train], [0.1, 0.2, 0.4])
    speed = learning_speed({"kinematic": [fast, fast], "physics": [slow, fast]})
    assert speed["kinematic"]["reward_f1"] == [1200.0, 1200.0]
    assert speed["physics"]["reward_f1"] == [1800.0, 1200.0]
    assert speed["physics"]["known_train"] == [1800.0, 1200.0]
    assert np.isnan(speed["physics"]["sr_train"][0]) and speed["physics"]["sr_train"][1] == 1200.0
    assert [m.key for m in milestones()] == ["reward_f1", "known_train", "sr_train", "sr_grow"]
    text = learning_speed_markdown(speed, ("kinematic", "physics"))
    assert f"all {n_train} train goals described" in text
    assert "1200 ± 0 (2/2)" in text and "1200 (1/2)" in text  # the stalled run is counted, not averaged
    assert "never (0/2)" not in text
    empty = learning_speed_markdown({"kinematic": {}, "physics": {}}, ("kinematic", "physics"))
    assert empty == "No training metrics.\n"
