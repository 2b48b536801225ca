"""The native vector env: N arenas as arrays, equal to N single envs; autoreset; per-arena goals."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import imagine_phys  # noqa: F401
from grammar.goals import GoalError
from imagine_phys.envs.vector import PlaygroundVectorEnv
from imagine_phys.expert import ScriptedExpert
from imagine_phys.scene.model import scene_to_dicts

KINEMATIC = "ImaginePhys/PlaygroundKinematic-v0"
GOALS = ["Grasp any animal", None, "Grow any plant", "Go top left", "Grasp any red thing", "Grow any living_thing"]


def test_make_vec_is_native():
    env = gym.make_vec(KINEMATIC, num_envs=5)
    assert isinstance(env.unwrapped, PlaygroundVectorEnv)
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert env.observation_space.shape == (5, 240) and env.action_space.shape == (5, 3)
    assert env.single_observation_space.shape == (240,) and env.unwrapped.max_episode_steps == 50
    obs, _info = env.reset(seed=0)
    assert obs.shape == (5, 240) and obs.dtype == np.float32 and env.observation_space.contains(obs)


def test_vector_equals_singles_with_the_same_scenes_and_actions():
    n, steps = len(GOALS), 50
    source = gym.make_vec(KINEMATIC, num_envs=n)
    source.reset(seed=1, options={"goals": GOALS})
    scenes = [scene_to_dicts(source.unwrapped.scene, i) for i in range(n)]
    for scene in scenes:  # crowd the objects so that grasps, growth and contacts happen under random actions
        for obj in scene:
            obj["position"] = [0.3 * v for v in obj["position"]]
    vec = gym.make_vec(KINEMATIC, num_envs=n)
    vobs, _ = vec.reset(seed=2, options={"goals": GOALS, "scenes": scenes})
    singles = [gym.make(KINEMATIC) for _ in range(n)]
    sobs = [e.reset(seed=3, options={"goal": g, "scene": s})[0] for e, g, s in zip(singles, GOALS, scenes, strict=True)]
    assert np.array_equal(vobs, np.stack(sobs))
    rng = np.random.default_rng(0)
    expert = ScriptedExpert()
    rewarded = 0
    for t in range(steps):
        actions = expert.act(vec.unwrapped.playground) if t % 2 else rng.uniform(-1, 1, size=(n, 3))
        vobs, vrew, vterm, vtrunc, vinfo = vec.step(actions.astype(np.float32))
        results = [e.step(a.astype(np.float32)) for e, a in zip(singles, actions, strict=True)]
        final = vinfo["final_obs"] if vtrunc.any() else vobs
        assert np.array_equal(final, np.stack([r[0] for r in results]))
        assert vrew.tolist() == [r[1] for r in results]
        assert vtrunc.tolist() == [r[3] for r in results] and not vterm.any()
        rewarded += int(vrew.sum())
    assert vtrunc.all()
    assert list(vinfo["descriptions"]) == [r[4]["descriptions"] for r in results]
    assert rewarded > 0 and any(d["extra"] or any("Grow" in s for s in d["train"]) for d in vinfo["descriptions"])


def test_same_step_autoreset_with_the_same_goal():
    env = gym.make_vec(KINEMATIC, num_envs=4)
    env.reset(seed=0, options={"goals": GOALS[:4]})
    first_scene = env.unwrapped.scene.take(np.arange(4))
    for t in range(1, 51):
        obs, _reward, _terminated, truncated, info = env.step(np.tile([0.5, 0.5, 1.0], (4, 1)).astype(np.float32))
        assert truncated.all() == (t == 50) and ("descriptions" in info) == (t == 50)
    assert info["_final_obs"].all() and info["_descriptions"].all()
    assert not obs[:, 120:].any()  # the returned obs starts the new episode (o_t - o_0 = 0)
    assert np.allclose(info["final_obs"][:, 0:2], 1.2)  # the final obs is the last state
    assert all(set(d) == {"train", "test", "extra"} and "Go top right" in d["train"] for d in info["descriptions"])
    pg = env.unwrapped.playground
    assert [pg.goal(i) for i in range(4)] == GOALS[:4] and (pg.steps == 0).all()
    assert not np.array_equal(pg.scene.position, first_scene.position)
    _, _, _, truncated, info = env.step(np.zeros((4, 3), dtype=np.float32))
    assert not truncated.any() and set(info) == {"is_success", "_is_success", "goal", "_goal"}


def test_autoreset_random_and_callback():
    env = gym.make_vec(KINEMATIC, num_envs=3, max_episode_steps=5, autoreset_goals="random")
    env.reset(seed=0, options={"goal": "Grasp red cat"})
    for _ in range(5):
        env.step(np.zeros((3, 3), dtype=np.float32))
    assert [env.unwrapped.playground.goal(i) for i in range(3)] == [None] * 3
    calls = []

    def next_goals(ids, rng):
        calls.append(ids.tolist())
        return ["Grow any plant"] * len(ids)

    env = gym.make_vec(KINEMATIC, num_envs=3, max_episode_steps=5, autoreset_goals=next_goals)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros((3, 3), dtype=np.float32))
    pg = env.unwrapped.playground
    assert calls == [[0, 1, 2]] and [pg.goal(i) for i in range(3)] == ["Grow any plant"] * 3
    assert all(pg.scene.objects(i)[1].type == "water" for i in range(3))


def test_per_arena_goals_and_broadcast_goal():
    env = gym.make_vec(KINEMATIC, num_envs=len(GOALS))
    env.reset(seed=0, options={"goals": GOALS})
    pg = env.unwrapped.playground
    assert [pg.goal(i) for i in range(len(GOALS))] == GOALS
    env.reset(seed=0, options={"goal": "Grasp red cat"})
    assert all(pg.scene.objects(i)[0].type == "cat" for i in range(len(GOALS)))
    with pytest.raises(GoalError):
        env.reset(options={"goals": ["Go top", "Jump", None, None, None, None]})
    with pytest.raises(ValueError, match="one entry per arena"):
        env.reset(options={"goals": ["Go top"]})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"goal_list": []})


def test_reset_mask_resets_only_some_arenas():
    env = gym.make_vec(KINEMATIC, num_envs=3)
    env.reset(seed=0, options={"goal": "Go top"})
    for _ in range(3):
        env.step(np.tile([0.0, 1.0, 0.0], (3, 1)).astype(np.float32))
    obs, _ = env.reset(options={"reset_mask": [False, True, False], "goals": ["Grasp red cat"]})
    pg = env.unwrapped.playground
    assert pg.steps.tolist() == [3, 0, 3] and [pg.goal(i) for i in range(3)] == ["Go top", "Grasp red cat", "Go top"]
    assert obs[1, 1] == 0.0 and obs[0, 1] == pytest.approx(0.45)


def test_non_finite_actions_raise():
    env = gym.make_vec(KINEMATIC, num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[0, 0, 0], [np.nan, 0, 0]], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 3), dtype=np.float32))
