"""Reward dataset builder: shapes, exact state rebuild, labels = the social partner's, determinism, save/load."""

from pathlib import Path

import numpy as np
import pytest

from grammar.split import make_split
from imagine_phys.envs.obs_oracle import ObservationOracle
from imagine_phys.envs.playground import Playground
from imagine_phys.expert import ScriptedExpert
from imagine_phys.reward.dataset import (
    DYNAMIC_COLUMNS,
    EXPERT,
    MODES,
    RANDOM,
    BehaviourMix,
    DatasetConfig,
    build_dataset,
    load_dataset,
    load_or_build,
    manifest_path,
    rollout_chunk,
    save_dataset,
)

SMALL = DatasetConfig(trajectories=300, arenas=128, seed=3)


@pytest.fixture(scope="module")
def dataset():
    return build_dataset(SMALL)


@pytest.fixture(scope="module")
def physics_dataset():
    return build_dataset(DatasetConfig(trajectories=60, arenas=60, seed=5, backend="physics"))


def test_shapes_and_manifest(dataset) -> None:
    split = make_split()
    n, t1 = 300, SMALL.episode_steps + 1
    assert dataset.goals == (*split.train, *split.test) and len(dataset.goals) == 255
    assert dataset.initial.shape == (n, 120) and dataset.dynamic.shape == (n, t1, len(DYNAMIC_COLUMNS))
    assert dataset.trajectory_states(np.arange(5)).shape == (5, t1, 240)
    assert dataset.final_said.shape == (n, 255) and dataset.final_said.dtype == bool
    assert set(np.unique(dataset.mode)) == set(range(len(MODES)))
    manifest = dataset.manifest
    assert manifest["backend"] == "kinematic" and manifest["count"] == n and manifest["seed"] == 3
    assert manifest["noise"] == SMALL.noise and manifest["format_version"] == 1 and "created" in manifest


def test_states_rebuild_the_env_observations_exactly() -> None:
    config = DatasetConfig(trajectories=40, arenas=40, seed=11)
    split = make_split()
    goals = (*split.train, *split.test)
    chunk = rollout_chunk(Playground(40), ScriptedExpert(noise=config.noise), np.random.default_rng(11), config,
                          goals, record_states=True)
    rebuilt = build_dataset(config).trajectory_states(np.arange(40))
    assert np.array_equal(rebuilt, chunk.full_states)
    assert np.array_equal(rebuilt[:, 0, 120:], np.zeros((40, 120), dtype=np.float32))  # s_0 has zero deltas


@pytest.mark.parametrize("which", ["dataset", "physics_dataset"])
def test_final_labels_are_the_social_partners_and_the_oracle_agrees(which: str, request) -> None:
    ds = request.getfixturevalue(which)
    n = len(ds)
    oracle = ds.labels(np.arange(n), np.full(n, ds.episode_steps))
    assert np.array_equal(oracle, ds.final_said)
    # the partner's own words, re-derived for a few episodes: the train/test sets split as the grammar says
    split = make_split()
    for e in range(10):
        assert set(ds.said(e, "train")) <= set(split.train) and set(ds.said(e, "test")) <= set(split.test)
        assert sorted(ds.said(e)) == sorted(ds.said(e, "train") + ds.said(e, "test"))


def test_intermediate_labels_follow_the_trajectory(dataset) -> None:
    # an expert Grasp episode that succeeds is not yet successful at s_0 (nothing is held at the start)
    grasp = [e for e in range(len(dataset)) if dataset.mode[e] == EXPERT and dataset.goals[dataset.goal[e]]
             .startswith("Grasp") and dataset.final_said[e, dataset.goal[e]]]
    assert grasp
    eps = np.array(grasp)
    at_start = dataset.labels(eps, np.zeros(len(eps), dtype=np.int64))
    assert not at_start[np.arange(len(eps)), dataset.goal[eps]].any()
    # labels at every step agree with the oracle on the rebuilt states
    steps = np.random.default_rng(0).integers(0, 51, size=len(eps))
    direct = ObservationOracle().all_pairs(dataset.states(eps, steps), ["Go center", dataset.goals[0]])
    assert np.array_equal(dataset.labels(eps, steps, ["Go center", dataset.goals[0]]), direct)


def test_behaviours_give_realistic_negatives(dataset) -> None:
    reached = dataset.final_said[np.arange(len(dataset)), dataset.goal]
    assert reached[dataset.mode == EXPERT].mean() > 0.9  # the noisy expert almost always succeeds
    assert reached[dataset.mode != EXPERT].mean() < 0.6  # other behaviours mostly do not
    assert (dataset.pursued[dataset.mode == RANDOM] == -1).all()
    assert (dataset.goal >= len(make_split().train)).any()  # test goals are drawn too


def test_determinism_given_the_seed(dataset) -> None:
    again = build_dataset(SMALL)
    for name in ("initial", "dynamic", "goal", "pursued", "mode", "switch_step", "final_said"):
        assert np.array_equal(getattr(again, name), getattr(dataset, name)), name
    other = build_dataset(DatasetConfig(trajectories=300, arenas=128, seed=4))
    assert not np.array_equal(other.dynamic, dataset.dynamic)


def test_train_goal_set_and_mix_are_honoured() -> None:
    ds = build_dataset(DatasetConfig(trajectories=100, arenas=100, goal_set="train", mix=BehaviourMix(1, 0, 0, 0)))
    n_train = len(make_split().train)
    assert (ds.goal < n_train).all() and (ds.mode == EXPERT).all() and (ds.pursued == ds.goal).all()


def test_save_load_round_trip(dataset, tmp_path: Path) -> None:
    path = save_dataset(dataset, tmp_path / "set.npz")
    manifest = manifest_path(path)
    assert manifest.exists() and '"format_version": 1' in manifest.read_text()
    loaded = load_dataset(path)
    assert loaded.goals == dataset.goals and loaded.manifest["count"] == len(dataset)
    for name in ("initial", "dynamic", "goal", "pursued", "mode", "switch_step", "final_said"):
        assert np.array_equal(getattr(loaded, name), getattr(dataset, name)), name
    assert np.array_equal(loaded.final_states(), dataset.final_states())


def test_load_or_build_reuses_a_matching_file(tmp_path: Path) -> None:
    config = DatasetConfig(trajectories=20, arenas=20)
    path = tmp_path / "d.npz"
    first, built = load_or_build(config, path)
    second, built_again = load_or_build(config, path)
    assert built and not built_again and np.array_equal(first.dynamic, second.dynamic)
    _, rebuilt = load_or_build(DatasetConfig(trajectories=20, arenas=20, noise=0.1), path)
    assert rebuilt


def test_bad_format_version_is_refused(dataset, tmp_path: Path) -> None:
    from dataclasses import replace

    path = save_dataset(replace(dataset, manifest={**dataset.manifest, "format_version": 99}), tmp_path / "x.npz")
    with pytest.raises(ValueError, match="format"):
        load_dataset(path)
