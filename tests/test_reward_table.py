"""Reward table: the episode split, F1 aggregation (known inputs → known mean/std), a capped fit and a smoke run."""

import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from grammar.split import TYPE_NAMES, make_split
from imagine_phys.reward.dataset import DatasetConfig, build_dataset
from imagine_phys.reward.models import RewardModel, RewardModelConfig
from imagine_phys.reward.or_net import load_or_net
from imagine_phys.reward.table import (
    FitSummary,
    RunResult,
    TableConfig,
    aggregate,
    f1_scores,
    fit_capped,
    plot_table,
    run_table,
    split_episodes,
    summarise,
    train_goal_episodes,
    training_memory,
)
from imagine_phys.reward.trainer import RewardTrainConfig


@pytest.fixture(scope="module")
def or_net(tmp_path_factory: pytest.TempPathFactory) -> torch.nn.Module:
    return load_or_net(path=Path(tmp_path_factory.mktemp("or")) / "or.pt")


@pytest.fixture(scope="module")
def dataset():
    return build_dataset(DatasetConfig(trajectories=600, arenas=300, seed=1))


def test_aggregate_known_values() -> None:
    stat = aggregate([0.2, 0.4, 0.6])
    assert stat["mean"] == pytest.approx(0.4) and stat["std"] == pytest.approx(math.sqrt(0.08 / 3))
    assert aggregate([0.5, float("nan"), 0.7]) == pytest.approx({"mean": 0.6, "std": 0.1})
    assert aggregate([float("nan")]) == {"mean": None, "std": None}
    assert aggregate([0.9]) == {"mean": 0.9, "std": 0.0}


def _run(arch: str, seed: int, train: float, test: float) -> RunResult:
    fit = FitSummary(epochs=3, best_epoch=2, best_val_f1=0.5, batches=30, seconds=1.0, stopped_by="max_epochs")
    by_type = {t: test + 0.01 * i for i, t in enumerate(TYPE_NAMES)}
    return RunResult(arch, seed, train, test, by_type, fit, eval_seconds=0.5)


def test_summarise_means_and_stds_per_architecture() -> None:
    runs = [_run("mar", 0, 0.9, 0.5), _run("mar", 1, 1.0, 0.7), _run("far", 0, 0.4, 0.2), _run("far", 1, 0.6, 0.2)]
    table = summarise(runs, {"seeds": [0, 1]})
    assert set(table) == {"mar", "far", "budget"}
    assert table["mar"]["f1_train"] == pytest.approx({"mean": 0.95, "std": 0.05})
    assert table["mar"]["f1_test"] == pytest.approx({"mean": 0.6, "std": 0.1})
    assert table["far"]["f1_train"] == pytest.approx({"mean": 0.5, "std": 0.1})
    assert table["far"]["by_type"]["type3"] == pytest.approx({"mean": 0.22, "std": 0.0})
    assert list(table["mar"]["by_type"]) == list(TYPE_NAMES)


def test_f1_scores_macro_over_train_test_and_types() -> None:
    split = make_split()
    goals = (*split.train, *split.test)
    labels = np.zeros((4, len(goals)), dtype=bool)
    pred = np.zeros_like(labels)
    labels[:2, :] = True  # every goal has two positives
    pred[:2, : len(split.train)] = True  # train goals perfect (F1 1)
    pred[0, len(split.train):] = True  # test goals: TP 1, FN 1 → F1 2/3
    type1 = [goals.index(g) for g in split.test_by_type["type1"]]
    pred[:, type1] = True  # type1: TP 2, FP 2 → F1 2/3 as well
    f1_train, f1_test, by_type, per_goal = f1_scores(pred, labels, goals)
    assert f1_train == pytest.approx(1.0) and f1_test == pytest.approx(2 / 3)
    assert by_type["type1"] == pytest.approx(2 / 3) and by_type["type5"] == pytest.approx(2 / 3)
    assert per_goal[split.train[0]] == pytest.approx(1.0)


def test_split_trains_on_train_goal_episodes_and_holds_out_the_rest(dataset) -> None:
    episodes = split_episodes(dataset, 0.25, np.random.default_rng(0))
    n_train = len(make_split().train)
    assert len(np.intersect1d(episodes.train, episodes.heldout)) == 0
    assert len(episodes.train) + len(episodes.heldout) == len(dataset)
    assert (dataset.goal[episodes.train] < n_train).all() and (dataset.pursued[episodes.train] < n_train).all()
    candidates = train_goal_episodes(dataset).sum()
    assert len(episodes.train) == candidates - round(0.25 * candidates)
    assert set(np.flatnonzero(dataset.goal >= n_train)) <= set(episodes.heldout)


def test_training_memory_holds_final_states_with_train_descriptions_only(dataset) -> None:
    episodes = np.arange(50)
    memory = training_memory(dataset, episodes)
    split = make_split()
    assert np.array_equal(memory.states[:50], dataset.final_states(episodes))
    assert set(memory.goals) <= set(split.train)
    cols = [dataset.column(g) for g in split.train]
    assert np.array_equal(memory.labels(split.train), dataset.final_said[episodes][:, cols])


def test_fit_capped_stops_at_the_deadline_and_keeps_the_best_weights(dataset, or_net) -> None:
    memory = training_memory(dataset, np.arange(300))
    model = RewardModel(RewardModelConfig(seed=0), or_module=or_net)
    config = RewardTrainConfig(max_epochs=50, batches_per_epoch=5, val_recent=300, val_fraction=0.2)
    summary = fit_capped(model, memory, memory.goals, config, deadline=time.perf_counter())
    assert summary.stopped_by == "time" and summary.epochs == 1 and summary.batches == 5
    assert summary.best_epoch in (0, 1) and 0.0 <= summary.best_val_f1 <= 1.0


def test_smoke_run_writes_the_table(dataset, or_net, tmp_path: Path) -> None:
    config = TableConfig(seeds=(0,), max_epochs=2, batches_per_epoch=5, test_states=600, heldout_fraction=0.3)
    table = run_table(dataset, config, or_module=or_net)
    assert set(table) == {"mar", "far", "budget"}
    for arch in ("mar", "far"):
        assert set(table[arch]) == {"f1_train", "f1_test", "by_type"}
        assert set(table[arch]["by_type"]) == set(TYPE_NAMES)
        cells = [table[arch]["f1_train"], table[arch]["f1_test"], *table[arch]["by_type"].values()]
        for cell in cells:
            assert set(cell) == {"mean", "std"}
            assert cell["mean"] is None or 0.0 <= cell["mean"] <= 1.0
        assert table[arch]["f1_train"]["mean"] is not None and table[arch]["f1_test"]["mean"] is not None
    budget = table["budget"]
    assert budget["dataset"]["trajectories"] == 600 and budget["seeds"] == [0] and budget["threads"] == 1
    assert budget["epochs"] == {"mar": [2], "far": [2]} and budget["batches"] == {"mar": [10], "far": [10]}
    assert len(budget["runs"]) == 2
    path = tmp_path / "table.json"
    path.write_text(json.dumps(table))  # JSON-serialisable as is
    png = plot_table(json.loads(path.read_text()), tmp_path / "table.png")
    assert png.stat().st_size > 1000


def test_table_runs_the_word_sum_encoder_with_restarts_and_records_them(dataset, or_net) -> None:
    config = TableConfig(seeds=(0,), architectures=("mar",), max_epochs=2, batches_per_epoch=5, test_states=300,
                         heldout_fraction=0.3, encoder="bag", restarts=1, restart_below=1.01)
    runs: list[RunResult] = []
    table = run_table(dataset, config, or_module=or_net, on_run=runs.append)
    budget = table["budget"]
    assert (budget["encoder"], budget["restarts"], budget["restart_below"]) == ("bag", 1, 1.01)
    assert budget["or_net"] == "given module"
    # restart_below above any F1 forces the one restart: two fits, each scored, the better kept
    (run,) = runs
    assert len(run.fit.fit_scores) == 2 and run.fit.kept_fit in (0, 1)
    assert run.fit.best_val_f1 == max(run.fit.fit_scores)
    assert json.loads(json.dumps(budget))["runs"][0]["fit_scores"] == list(run.fit.fit_scores)
    # the encoder reaches the model: the same seed and batches with the LSTM score otherwise
    lstm: list[RunResult] = []
    run_table(dataset, replace(config, encoder="lstm"), or_module=or_net, on_run=lstm.append)
    assert lstm[0].fit.fit_scores != run.fit.fit_scores


def test_restarts_go_only_to_the_architectures_named(dataset, or_net) -> None:
    config = TableConfig(seeds=(0,), architectures=("mar", "far"), max_epochs=2, batches_per_epoch=5,
                         test_states=300, heldout_fraction=0.3, encoder="bag", restarts=1, restart_below=1.01,
                         restart_architectures=("mar",))
    runs: list[RunResult] = []
    table = run_table(dataset, config, or_module=or_net, on_run=runs.append)
    fits = {run.architecture: len(run.fit.fit_scores) for run in runs}
    # restart_below above any F1 would refit both: only MAR is refitted, FAR is fitted once
    assert fits == {"mar": 2, "far": 1}
    assert table["budget"]["restart_architectures"] == ["mar"]


def test_an_unknown_restart_architecture_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"unknown \['MAR'\]; choose among \['mar', 'far'\]"):
        TableConfig(restart_architectures=("MAR",))
