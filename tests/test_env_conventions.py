"""Gymnasium conventions of both registered envs: rgb_array rendering, ``info["is_success"]`` / ``info["goal"]``,
one episode-length knob, resets that raise (and leave the env usable under ``gym.make``'s wrappers), 3 objects."""

from __future__ import annotations

import importlib.util
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit

import imagine_phys  # noqa: F401
from grammar.goals import GoalError
from imagine_phys.envs.playground import RENDER_FPS, PlaygroundEnv
from imagine_phys.envs.registry import ENVS
from imagine_phys.envs.render import AGENT_CLOSED, AGENT_OPEN, FLOOR, Rasteriser, RenderConfig

IDS = [e.id for e in ENVS]
#: Objects apart from each other and from the agent's start (0, 0).
APART = [
    {"type": "cat", "rgb": [0.9, 0.1, 0.15], "size": 0.3, "position": [0.6, 0.5]},
    {"type": "water", "rgb": [0.1, 0.2, 0.9], "size": 0.2, "position": [-0.6, 0.6]},
    {"type": "lamp", "rgb": [0.1, 0.8, 0.1], "size": 0.25, "position": [0.5, -0.6]},
]
OPEN, CLOSE, RIGHT, LEFT = [0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 0.0, -1.0]


def act(values: list[float]) -> np.ndarray:
    return np.array(values, dtype=np.float32)


def u8(rgb: list[float]) -> list[int]:
    return np.rint(np.asarray(rgb) * 255).astype(int).tolist()


# ------------------------------------------------------------------------------------------------------- rendering
@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_frames_under_gym_make(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["rgb_array"] and env.metadata["render_fps"] == RENDER_FPS == 10
    env.reset(seed=0, options={"goal": "Grasp any animal"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium's passive render check has nothing to say
        frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.shape == (256, 256, 3) and frame.dtype == np.uint8
    env.step(env.action_space.sample())
    assert env.render().shape == (256, 256, 3)
    small = gym.make(env_id, render_mode="rgb_array", render_config=RenderConfig(size=64))
    small.reset(seed=0)
    assert small.render().shape == (64, 64, 3)


@pytest.mark.parametrize("env_id", IDS)
def test_objects_are_drawn_in_their_colours_at_their_positions_and_sizes(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0, options={"scene": APART})
    frame = env.render()
    raster = Rasteriser()
    px = 1.0 / raster.scale  # one pixel in world units
    for obj in APART:
        centre, radius = np.array(obj["position"]), obj["size"] / 2
        for offset, expected in [(0.0, u8(obj["rgb"])), (radius - 2 * px, u8(obj["rgb"])), (radius + 2 * px, FLOOR)]:
            for direction in ([1, 0], [0, 1], [-1, 0], [0, -1]):
                row, col = raster.to_pixel(centre + offset * np.array(direction))
                assert frame[row, col].tolist() == list(expected), (obj["type"], offset, direction)
    wall_row, wall_col = raster.to_pixel(np.array([0.0, 1.25]))
    assert frame[wall_row, wall_col].tolist() != list(FLOOR)  # the wall band outside the arena


@pytest.mark.parametrize("env_id", IDS)
def test_agent_colour_follows_the_gripper_and_its_position(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0, options={"scene": APART})
    raster = Rasteriser()
    for action, colour in [(OPEN, AGENT_OPEN), (CLOSE, AGENT_CLOSED), (OPEN, AGENT_OPEN)]:
        env.step(act(action))
        frame = env.render()
        row, col = raster.to_pixel(env.unwrapped.backend.agent_pos[0])
        assert frame[row, col].tolist() == list(colour)
    before = raster.to_pixel(env.unwrapped.backend.agent_pos[0])
    env.step(act(RIGHT))
    after = raster.to_pixel(env.unwrapped.backend.agent_pos[0])
    assert after[1] > before[1] + 5 and env.render()[after].tolist() == list(AGENT_OPEN)
    assert env.render()[before].tolist() == list(FLOOR)


@pytest.mark.parametrize("env_id", IDS)
def test_render_without_a_mode_warns_and_returns_none(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render mode"):
        assert env.render() is None
    with pytest.raises(ValueError, match="render_mode 'ansi' is not supported"):
        PlaygroundEnv(render_mode="ansi")


@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_list_collects_a_frame_per_step(env_id):
    env = gym.make(env_id, render_mode="rgb_array_list")  # gymnasium's RenderCollection over our rgb_array
    env.reset(seed=0)
    for _ in range(3):
        env.step(act(RIGHT))
    frames = env.render()
    assert len(frames) == 4 and all(f.shape == (256, 256, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[-1])  # the agent moved


@pytest.mark.skipif(importlib.util.find_spec("moviepy") is None, reason="RecordVideo needs moviepy (not a dependency)")
@pytest.mark.parametrize("env_id", IDS)
def test_record_video_writes_a_clip(env_id, tmp_path):
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make(env_id, render_mode="rgb_array", max_episode_steps=10), str(tmp_path))
    env.reset(seed=0)
    for _ in range(10):
        env.step(env.action_space.sample())
    env.close()
    assert list(tmp_path.glob("*.mp4"))


# ------------------------------------------------------------------------------------------------------------ info
@pytest.mark.parametrize("env_id", IDS)
def test_info_has_goal_and_is_success_on_every_step(env_id):
    env = gym.make(env_id)
    _, info = env.reset(seed=0, options={"scene": APART, "goal": "Go right"})
    assert info == {"goal": "Go right", "is_success": False}
    seen = []
    for action in [RIGHT, LEFT, RIGHT]:
        _, reward, _, _, info = env.step(act(action))
        assert isinstance(info["is_success"], bool) and info["goal"] == "Go right"
        assert info["is_success"] == (reward == 1.0)
        seen.append(info["is_success"])
    assert seen == [True, False, True]  # x = 0.15 (> 0.05), back near 0, 0.15 again
    env.reset(seed=0, options={"scene": APART})
    _, reward, _, _, info = env.step(act(RIGHT))
    assert info == {"goal": None, "is_success": False} and reward == 0.0


@pytest.mark.parametrize("env_id", IDS)
def test_vector_info_has_goal_and_is_success_arrays(env_id):
    goals = ["Go right", None, "Go left"]
    env = gym.make_vec(env_id, num_envs=3, max_episode_steps=2)
    _, info = env.reset(seed=0, options={"goals": goals, "scenes": [APART] * 3})
    assert info["goal"].tolist() == goals and info["is_success"].tolist() == [False] * 3
    assert info["_goal"].all() and info["_is_success"].all()
    _, reward, _, truncated, info = env.step(np.array([RIGHT, RIGHT, RIGHT], dtype=np.float32))
    assert info["is_success"].tolist() == [True, False, False] == (reward == 1.0).tolist() and not truncated.any()
    _, reward, _, truncated, info = env.step(np.array([RIGHT, LEFT, LEFT], dtype=np.float32))
    assert truncated.all() and info["goal"].tolist() == goals  # the ended episodes' goals, with their final state
    assert info["is_success"].tolist() == [True, False, False] == (reward == 1.0).tolist()


# -------------------------------------------------------------------------------------------------- episode length
def run_episode(env: gym.Env, limit: int = 500) -> tuple[int, dict]:
    """Steps until the episode ends; (its length, the last info). Asserts descriptions only come on that step."""
    env.reset(seed=0, options={"goal": "Grasp any animal"})
    for t in range(1, limit + 1):
        *_, terminated, truncated, info = env.step(env.action_space.sample())
        assert ("descriptions" in info) == (terminated or truncated)
        if terminated or truncated:
            return t, info
    raise AssertionError(f"no end within {limit} steps")


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("steps", [20, 50, 100])
def test_max_episode_steps_is_the_one_knob(env_id, steps):
    env = gym.make(env_id) if steps == 50 else gym.make(env_id, max_episode_steps=steps)
    length, info = run_episode(env)
    assert length == steps == env.unwrapped.max_episode_steps == env.spec.max_episode_steps
    assert set(info["descriptions"]) == {"train", "test", "extra"}
    assert run_episode(env)[0] == steps  # again after a reset


@pytest.mark.parametrize("env_id", IDS)
def test_episode_length_without_make(env_id):
    backend = gym.spec(env_id).kwargs["backend"]
    assert run_episode(PlaygroundEnv(backend))[0] == 50
    assert run_episode(PlaygroundEnv(backend, max_episode_steps=7))[0] == 7
    assert run_episode(TimeLimit(PlaygroundEnv(backend), 12))[0] == 12  # a TimeLimit set by hand is followed too
    assert run_episode(gym.make(env_id, max_episode_steps=-1))[0] == 50  # no TimeLimit: the env's own 50
    clash = TimeLimit(PlaygroundEnv(backend, max_episode_steps=30), 40)
    with pytest.raises(ValueError, match="set the length once"):
        clash.reset(seed=0)
    with pytest.raises(ValueError, match="positive int"):
        PlaygroundEnv(backend, max_episode_steps=0)


@pytest.mark.parametrize("env_id", IDS)
def test_vector_envs_follow_max_episode_steps(env_id):
    for mode in ("vector_entry_point", "sync"):
        env = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, max_episode_steps=7)
        env.reset(seed=0)
        for t in range(1, 8):
            *_, truncated, info = env.step(env.action_space.sample())
            assert truncated.all() == (t == 7) and ("descriptions" in info) == (t == 7), (mode, t)
        said = info["descriptions"]
        if mode == "sync":  # SyncVectorEnv nests dict infos: {"train": (N,) array, "_train": mask, ...}
            assert all(said[f"_{key}"].all() for key in ("train", "test", "extra"))
        else:
            assert all(set(d) == {"train", "test", "extra"} for d in said)


# ---------------------------------------------------------------------------------------------- resets that raise
BAD_OPTIONS = [
    ({"goal": "Grasp purple cat"}, GoalError, "purple"),
    ({"gaol": "Go top"}, ValueError, "unknown reset options"),
    ({"scene": APART[:2]}, ValueError, "exactly 3 objects are required"),
    ({"scene": [dict(APART[0], type="unicorn"), *APART[1:]]}, ValueError, r"scene\[0\]\.type"),
]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(("options", "error", "message"), BAD_OPTIONS)
def test_first_reset_that_raises_leaves_the_made_env_usable(env_id, options, error, message):
    env = gym.make(env_id)  # TimeLimit(OrderEnforcing(PassiveEnvChecker(env)))
    with pytest.raises(error, match=message):
        env.reset(seed=0, options=options)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        length, info = run_episode(env)
        assert length == 50 and "descriptions" in info
        assert run_episode(env)[0] == 50


@pytest.mark.parametrize("env_id", IDS)
def test_reset_that_raises_changes_nothing(env_id):
    reference, env = gym.make(env_id), gym.make(env_id)
    reference.reset(seed=1)
    env.reset(seed=1)
    with pytest.raises(GoalError, match="purple"):
        env.reset(seed=99, options={"goal": "Grasp purple cat"})  # neither reseeds nor draws a scene
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(env.action_space.sample())  # the episode it interrupted is over
    first, _ = reference.reset()
    second, _ = env.reset()
    assert np.array_equal(first, second)


@pytest.mark.parametrize("env_id", IDS)
def test_scene_needs_exactly_three_objects(env_id):
    env = gym.make(env_id)
    for objects in (APART[:1], APART[:2], [*APART, APART[0]]):
        with pytest.raises(ValueError, match=f"scene: exactly 3 objects are required .* got {len(objects)}"):
            env.reset(seed=0, options={"scene": objects})
    vec = gym.make_vec(env_id, num_envs=2)
    with pytest.raises(ValueError, match="exactly 3 objects are required"):
        vec.reset(seed=0, options={"scenes": [APART, APART[:2]]})
    assert env.reset(seed=0, options={"scene": APART})[0].shape == (240,)
