"""The single gymnasium env: registration, reset options, rewards, truncation, descriptions (checker, determinism
and pickling of every registered env: ``test_registered_envs.py``)."""

from __future__ import annotations

import importlib.util

import gymnasium as gym
import numpy as np
import pytest

import imagine_phys  # noqa: F401
from grammar.descriptions import describe
from grammar.goals import GoalError
from imagine_phys.envs.registry import ENVS, make_backend

KINEMATIC = "ImaginePhys/PlaygroundKinematic-v0"
CAT_SCENE = [
    {"type": "cat", "rgb": [0.9, 0.1, 0.15], "size": 0.25, "position": [0.1, 0.0]},
    {"type": "water", "rgb": [0.1, 0.2, 0.9], "size": 0.2, "position": [-0.6, 0.6]},
    {"type": "lamp", "rgb": [0.1, 0.8, 0.1], "size": 0.3, "position": [0.6, -0.6]},
]


@pytest.fixture
def env():
    env = gym.make(KINEMATIC)
    yield env
    env.close()


def test_registry_table():
    assert [e.id for e in ENVS] == [KINEMATIC, "ImaginePhys/PlaygroundPhysics-v0"]
    for entry in ENVS:
        spec = gym.spec(entry.id)
        assert spec.max_episode_steps == 50 and spec.vector_entry_point is not None
        assert spec.kwargs["backend"] == entry.backend
    with pytest.raises(ValueError, match="unknown backend"):
        make_backend("magic", 1)
    with pytest.raises(ValueError, match="physics config"):
        make_backend("kinematic", 1, physics=object())


@pytest.mark.skipif(importlib.util.find_spec("imagine_phys.envs.physics_sim") is None, reason="no physics backend yet")
def test_physics_env_uses_the_same_layer():
    env = gym.make("ImaginePhys/PlaygroundPhysics-v0")
    obs, _ = env.reset(seed=0, options={"goal": "Grasp red cat"})
    assert obs.shape == (240,) and env.unwrapped.playground.backend_name == "physics"


def test_goal_option_organises_and_reports(env):
    _obs, info = env.reset(seed=0, options={"goal": "Grow any plant"})
    objects = env.unwrapped.scene.objects(0)
    assert info == {"goal": "Grow any plant", "is_success": False} and env.unwrapped.goal == "Grow any plant"
    assert objects[1].type == "water"
    _, info = env.reset(seed=0)
    assert info == {"goal": None, "is_success": False} and env.unwrapped.goal is None


def test_invalid_goals_and_options_raise(env):
    with pytest.raises(GoalError, match="purple"):
        env.reset(options={"goal": "Grasp purple cat"})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"gaol": "Go top"})
    with pytest.raises(ValueError, match=r"scene\[0\]\.type"):
        env.reset(options={"scene": [dict(CAT_SCENE[0], type="unicorn"), *CAT_SCENE[1:]]})


def test_organise_for_accepts_imagined_goals(env):
    _, info = env.reset(seed=0, options={"organise_for": "Grasp red blue cat"})
    first = env.unwrapped.scene.objects(0)[0]
    assert (first.type, first.color) == ("cat", "red") and info["goal"] is None


def test_scene_option_sets_objects_and_agent(env):
    _obs, _ = env.reset(seed=0, options={"scene": CAT_SCENE, "goal": "Grasp red cat"})
    objects = env.unwrapped.scene.objects(0)
    assert [(o.type, o.color, o.size, o.position) for o in objects] == [
        ("cat", "red", 0.25, (0.1, 0.0)), ("water", "blue", 0.2, (-0.6, 0.6)), ("lamp", "green", 0.3, (0.6, -0.6))
    ]
    b = env.unwrapped.backend
    assert b.agent_pos[0].tolist() == [0.0, 0.0] and not b.gripper_closed[0] and b.held[0] == -1


def test_reward_follows_the_goal_state(env):
    env.reset(seed=0, options={"scene": CAT_SCENE, "goal": "Grasp red cat"})
    rewards = [env.step(np.array(a, dtype=np.float32))[1] for a in ([0, 0, -1], [0, 0, 1], [0, 0, 1], [0, 0, -1])]
    assert rewards == [0.0, 1.0, 1.0, 0.0]
    env.reset(seed=0, options={"scene": CAT_SCENE, "goal": "Go right"})
    assert env.step(np.array([1.0, 0.0, 0.0]))[1] == 1.0  # x = 0.15 > 0.05
    env.reset(seed=0, options={"scene": CAT_SCENE})
    assert all(env.step(np.array([0.0, 0.0, 1.0]))[1] == 0.0 for _ in range(3))  # no goal: no reward


def test_grow_reward_and_unachievable_goal(env):
    scene = [dict(CAT_SCENE[0], position=[0.5, 0.5]), dict(CAT_SCENE[1], position=[0.5, 0.7]), CAT_SCENE[2]]
    env.reset(seed=0, options={"scene": scene, "goal": "Grow any animal"})
    assert env.step(np.zeros(3))[1] == 1.0
    env.reset(seed=0, options={"scene": scene, "goal": "Grow green lamp"})
    assert env.step(np.zeros(3))[1] == 0.0


def test_truncation_and_descriptions(env):
    env.reset(seed=0, options={"scene": CAT_SCENE, "goal": "Grasp red cat"})
    for t in range(1, 51):
        _obs, _reward, terminated, truncated, info = env.step(np.array([0.0, 0.0, 1.0]))
        assert not terminated and truncated == (t == 50)
        assert ("descriptions" in info) == (t == 50)
    said = info["descriptions"]
    assert set(said) == {"train", "test", "extra"} and all(v == sorted(v) for v in said.values())
    assert "Grasp red cat" in said["train"] and "Grasp any animal" in said["test"]
    assert said == describe(env.unwrapped.outcome()).as_lists()


@pytest.mark.parametrize("bad", [[np.nan, 0, 0], [0, np.inf, 0], [0, 0, -np.inf]])
def test_non_finite_actions_raise(env, bad):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array(bad, dtype=np.float32))


def test_actions_are_clipped(env):
    env.reset(seed=0, options={"scene": CAT_SCENE})
    obs, *_ = env.step(np.array([5.0, -3.0, 0.0]))
    assert obs[0:2] == pytest.approx([0.15, -0.15])


def test_unwrapped_state_for_tools(env):
    env.reset(seed=0, options={"scene": CAT_SCENE, "goal": "Grasp red cat"})
    env.step(np.array([0.0, 0.0, 1.0]))
    u = env.unwrapped
    outcome = u.outcome()
    assert outcome.objects[0].held and outcome.objects[0].type == "cat"
    assert u.scene.size[0].tolist() == [0.25, 0.2, 0.3] and u.backend.held[0] == 0


def test_zone_map_agrees_with_zones_of():
    from grammar.descriptions import zones_of
    from grammar.vocabulary import DEFAULT_VOCABULARY as V
    from imagine_phys.scene.goal_check import ZoneMap

    zones = ZoneMap()
    edges = [-1.2, -0.25, -0.05, 0.0, 0.05, 0.25, 1.2]
    rng = np.random.default_rng(0)
    points = np.concatenate([np.array([(x, y) for x in edges for y in edges]), rng.uniform(-1.2, 1.2, (3000, 2))])
    codes = zones.codes(points)
    for (x, y), code in zip(points, codes, strict=True):
        names = zones_of(float(x), float(y))
        assert zones.names_by_code[int(code)] == names
        xy = np.array([x, y])
        inside = (xy > zones.low) & (xy < zones.high)
        assert {V.zones[z] for z in np.flatnonzero(inside.all(axis=1))} == set(names)


def test_batched_reward_equals_grammar_goal_satisfied():
    """For every goal of G_A, the per-step reward equals grammar's goal_satisfied on the symbolic outcome."""
    from grammar.descriptions import goal_satisfied
    from grammar.goals import achievable_goals, parse
    from imagine_phys.envs.playground import Playground

    goals = [str(g) for g in achievable_goals()]
    pg = Playground(len(goals))
    rng = np.random.default_rng(0)
    pg.reset_arenas(np.arange(len(goals)), rng, goals)
    pg.scene.position *= 0.3  # crowd the objects so that grasps and growth happen
    pg.backend.reset_arenas(np.arange(len(goals)), pg.scene.position, pg.scene.size, pg.scene.kind)
    hits = 0
    for _ in range(25):
        done = pg.step(rng.uniform(-1, 1, size=(len(goals), 3)) * [0.5, 0.5, 1.0])
        expected = [goal_satisfied(parse(g), pg.outcome(i)) for i, g in enumerate(goals)]
        assert done.tolist() == expected
        hits += int(done.sum())
    assert hits > 100
