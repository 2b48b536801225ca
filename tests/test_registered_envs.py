"""Every registered env (``imagine_phys.envs.registry.ENVS``, each backend): gymnasium's checker, the same
trajectory for the same seed, and pickled or deep-copied envs (single and vector) that continue identically."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from test_physics_env import CROWDED, random_actions

import imagine_phys  # noqa: F401
from imagine_phys.envs.registry import ENVS

IDS = [entry.id for entry in ENVS]


def rollout(env: gym.Env, actions: np.ndarray) -> list[tuple]:
    """(obs, reward, terminated, truncated, info) of each step, then of the reset after each episode end (reset
    without a seed after the first end, with seed 11 after the others)."""
    out = []
    ends = 0
    for a in actions:
        result = env.step(a)
        out.append(result)
        if result[2] or result[3]:
            seed = None if ends == 0 else 11
            ends += 1
            obs, info = env.reset(seed=seed, options={"goal": "Grow any animal"})
            out.append((obs, None, None, None, info))
    return out


def assert_same(first: list[tuple], second: list[tuple]) -> None:
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4] and a[4] == b[4]


@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id: str) -> None:
    check_env(gym.make(env_id, render_mode="rgb_array").unwrapped)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory(env_id: str) -> None:
    def run(env: gym.Env, seed: int) -> list[tuple]:
        obs, info = env.reset(seed=seed, options={"goal": "Grow any animal"})
        return [(obs, None, None, None, info), *rollout(env, random_actions(seed, 120))]  # crosses two episode ends

    a, b = gym.make(env_id), gym.make(env_id)
    first = run(a, 7)
    assert sum(r[1] is None for r in first) == 3  # the first reset and one after each of the two episode ends
    assert_same(first, run(b, 7))
    other = run(a, 8)
    assert not all(np.array_equal(x[0], y[0]) for x, y in zip(first, other, strict=True))


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("env_id", IDS)
def test_copied_env_continues_identically(env_id: str, how: str) -> None:
    env = gym.make(env_id)
    env.reset(seed=3, options={"scene": CROWDED, "goal": "Grow any plant"})
    for _ in range(4):
        env.step(np.array([0.4, 0.0, 1.0], dtype=np.float32))  # walks into the cat: it is held
    assert env.unwrapped.backend.held[0] == 0
    clone = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    assert clone.unwrapped.backend.held[0] == 0 and clone.unwrapped.backend is not env.unwrapped.backend
    actions = random_actions(5, 80)
    assert_same(rollout(env, actions), rollout(clone, actions))


@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_is_seeded_and_picklable(env_id: str) -> None:
    def run(env: gym.vector.VectorEnv, seed: int) -> np.ndarray:
        obs, _ = env.reset(seed=seed, options={"goal": "Grow any animal"})
        rng = np.random.default_rng(seed)
        out = [obs]
        for _ in range(60):
            out.append(env.step(rng.uniform(-1, 1, size=(8, 3)).astype(np.float32))[0])
        return np.stack(out)

    a, b = gym.make_vec(env_id, num_envs=8), gym.make_vec(env_id, num_envs=8)
    assert np.array_equal(run(a, 4), run(b, 4))
    clone = pickle.loads(pickle.dumps(a))
    actions = np.random.default_rng(9).uniform(-1, 1, size=(70, 8, 3)).astype(np.float32)
    for act in actions:
        x, y = a.step(act), clone.step(act)
        assert np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1])
