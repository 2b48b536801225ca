"""Observation layout index by index (docs/observation.md, Layout): 240 float32 = [o_t, o_t - o_0], body + 3 × 39 per
object."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import imagine_phys  # noqa: F401
from grammar.vocabulary import DEFAULT_VOCABULARY as V
from imagine_phys.envs.observation import OBJECT_SIZE, frame_size, object_offset, object_substates, substate_columns

SCENE = [
    {"type": "cat", "rgb": [0.9, 0.1, 0.15], "size": 0.25, "position": [0.1, 0.0]},
    {"type": "water", "rgb": [0.1, 0.2, 0.9], "size": 0.2, "position": [-0.5, 0.5]},
    {"type": "algae", "rgb": [0.1, 0.8, 0.1], "size": 0.3, "position": [0.0, -0.7]},
]


@pytest.fixture
def env():
    env = gym.make("ImaginePhys/PlaygroundKinematic-v0")
    yield env
    env.close()


def test_sizes_and_dtype(env):
    obs, _ = env.reset(seed=0, options={"scene": SCENE})
    assert frame_size() == 120 and OBJECT_SIZE == 39 and obs.shape == (240,) and obs.dtype == np.float32
    assert [object_offset(i) for i in range(3)] == [3, 42, 81]
    assert env.observation_space.contains(obs)


def test_layout_index_by_index(env):
    obs, _ = env.reset(seed=0, options={"scene": SCENE})
    assert obs[0:3].tolist() == [0.0, 0.0, -1.0]  # x, y, gripper open
    for slot, spec in enumerate(SCENE):
        block = obs[3 + 39 * slot : 3 + 39 * (slot + 1)]
        onehot = np.zeros(32)
        onehot[V.types_sorted.index(spec["type"])] = 1.0
        assert np.array_equal(block[0:32], onehot)
        assert block[32:34] == pytest.approx(spec["position"])
        assert block[34] == pytest.approx(spec["size"])
        assert block[35:38] == pytest.approx(spec["rgb"])
        assert block[38] == -1.0
    assert V.types_sorted[0] == "algae" and obs[81] == 1.0  # alphabetical: algae is index 0
    assert V.types_sorted[-1] == "window"
    assert not obs[120:].any()  # o_0 - o_0


def test_dynamic_fields_and_deltas(env):
    o0, _ = env.reset(seed=0, options={"scene": SCENE})
    obs, *_ = env.step(np.array([0.0, 0.0, 1.0]))  # grasp the cat in contact
    assert obs[2] == 1.0 and obs[3 + 38] == 1.0 and obs[42 + 38] == -1.0
    assert obs[3 + 32 : 3 + 34].tolist() == [0.0, 0.0]  # the held cat is in the hand
    obs, *_ = env.step(np.array([1.0, 0.5, 1.0]))
    assert obs[0:2] == pytest.approx([0.15, 0.075])
    assert obs[3 + 32 : 3 + 34] == pytest.approx([0.15, 0.075])
    assert np.allclose(obs[120:], obs[:120] - o0[:120])
    assert obs[120 + 2] == 2.0 and obs[120 + 3 + 38] == 2.0  # gripper and held deltas
    assert not obs[120 + 3 : 120 + 3 + 32].any()  # the one-hot never changes


def test_growth_shows_in_size_and_delta(env):
    scene = [dict(SCENE[0], position=[0.5, 0.5]), dict(SCENE[1], position=[0.5, 0.7]), SCENE[2]]
    env.reset(seed=0, options={"scene": scene})
    obs, *_ = env.step(np.zeros(3))
    assert obs[3 + 34] == pytest.approx(0.29) and obs[120 + 3 + 34] == pytest.approx(0.04)


def test_object_substates(env):
    obs, _ = env.reset(seed=0, options={"scene": SCENE})
    obs, *_ = env.step(np.array([1.0, 0.0, 1.0]))
    sub = object_substates(obs)
    assert sub.shape == (3, 84)
    for i in range(3):
        assert np.array_equal(sub[i, :3], obs[:3]) and np.array_equal(sub[i, 3:6], obs[120:123])
        assert np.array_equal(sub[i, 6:45], obs[3 + 39 * i : 42 + 39 * i])
        assert np.array_equal(sub[i, 45:84], obs[123 + 39 * i : 162 + 39 * i])
    assert object_substates(np.stack([obs, obs])).shape == (2, 3, 84)


def _per_object_substates(obs: np.ndarray, num_objects: int, num_types: int) -> np.ndarray:
    """The sub-state definition spelled out object by object: [body, Δbody, obj_i, Δobj_i]."""
    half, width = frame_size(num_objects, num_types), num_types + 7
    rows = []
    for i in range(num_objects):
        obj = slice(object_offset(i, num_types), object_offset(i, num_types) + width)
        delta = slice(half + obj.start, half + obj.stop)
        rows.append(np.concatenate([obs[..., :3], obs[..., half : half + 3], obs[..., obj], obs[..., delta]], axis=-1))
    return np.stack(rows, axis=-2)


@pytest.mark.parametrize(("num_objects", "num_types"), [(3, len(V.types_sorted)), (2, len(V.types_sorted)), (4, 5)])
def test_substate_columns_match_the_per_object_definition(num_objects: int, num_types: int) -> None:
    obs = np.random.default_rng(num_objects).standard_normal((4, 5, 2 * frame_size(num_objects, num_types)))
    obs = obs.astype(np.float32)
    columns = substate_columns(num_objects, num_types)
    assert columns.shape == (num_objects, 2 * (3 + num_types + 7)) and columns.dtype == np.int64
    assert not columns.flags.writeable and substate_columns(num_objects, num_types) is columns
    sub = object_substates(obs, num_objects, num_types)
    assert sub.dtype == np.float32 and sub.flags.c_contiguous
    np.testing.assert_array_equal(sub, _per_object_substates(obs, num_objects, num_types))
    np.testing.assert_array_equal(object_substates(obs[1, 2], num_objects, num_types), sub[1, 2])
    with pytest.raises(ValueError, match="width"):
        object_substates(obs[..., :-1], num_objects, num_types)
