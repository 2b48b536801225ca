"""The physics Playground env (``ImaginePhys/PlaygroundPhysics-v0``): snapshots, vector = N singles, config
overrides, and the observation layout it shares with the kinematic env (checker, determinism and pickling of every
registered env: ``test_registered_envs.py``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import imagine_phys  # noqa: F401
from grammar.vocabulary import DEFAULT_VOCABULARY as V
from imagine_phys.envs.observation import (
    BODY_SIZE,
    HELD_INDEX,
    OBJECT_SIZE,
    POS_SLICE,
    RGB_SLICE,
    SIZE_INDEX,
    TYPE_SLICE,
    object_substates,
)
from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.expert import ScriptedExpert
from imagine_phys.scene.model import scene_to_dicts

PHYSICS = "ImaginePhys/PlaygroundPhysics-v0"
KINEMATIC = "ImaginePhys/PlaygroundKinematic-v0"
GOALS = ["Grasp any animal", None, "Grow any plant", "Go top left", "Grasp any red thing", "Grow any living_thing"]
#: An explicit scene with every interaction close by: the agent starts next to the cat, the water next to the rose.
CROWDED = [
    {"type": "cat", "rgb": [0.9, 0.1, 0.15], "size": 0.25, "position": [0.2, 0.05]},
    {"type": "water", "rgb": [0.1, 0.2, 0.9], "size": 0.22, "position": [-0.25, 0.3]},
    {"type": "rose", "rgb": [0.1, 0.8, 0.1], "size": 0.27, "position": [-0.3, -0.25]},
]


def random_actions(seed: int, steps: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, size=(steps, 3)).astype(np.float32)


def test_snapshot_restore_in_place_repeats_the_trajectory():
    env = gym.make(PHYSICS)
    env.reset(seed=0, options={"scene": CROWDED, "goal": "Grow red cat"})
    backend = env.unwrapped.backend
    for a in random_actions(1, 8):
        env.step(a)
    data = backend.snapshot()
    actions = random_actions(2, 20)
    actions[:, 2] = np.where(np.arange(20) % 6 < 4, 1.0, -1.0)  # grasp and release while it runs
    first = [env.step(a)[:2] for a in actions]
    backend.restore(data)
    second = [env.step(a)[:2] for a in actions]
    for (obs_a, rew_a), (obs_b, rew_b) in zip(first, second, strict=True):
        assert np.array_equal(obs_a, obs_b) and rew_a == rew_b


def test_physics_override_takes_effect():
    env = gym.make(PHYSICS, physics=PhysicsConfig(substeps=4))
    assert env.unwrapped.backend.config.substeps == 4
    vec = gym.make_vec(PHYSICS, num_envs=2, physics=PhysicsConfig(substeps=4))
    assert vec.unwrapped.backend.config.substeps == 4
    moved = {}
    for substeps in (4, 8):
        e = gym.make(PHYSICS, physics=PhysicsConfig(substeps=substeps))
        far = [dict(o, position=[0.8, y]) for o, y in zip(CROWDED, (-0.8, 0.0, 0.8), strict=True)]
        e.reset(seed=0, options={"scene": far})
        moved[substeps] = float(e.step(np.array([-1.0, 0.0, -1.0], dtype=np.float32))[0][0])
    # the first step lags by one substep (Chipmunk integrates positions with the previous substep's velocity)
    assert moved[4] == pytest.approx(-0.15 * 3 / 4) and moved[8] == pytest.approx(-0.15 * 7 / 8)


def crowded_scenes(n: int, seed: int) -> list[list[dict]]:
    """Organised scenes pulled towards the centre (objects kept apart and off the agent), so contacts happen."""
    source = gym.make_vec(PHYSICS, num_envs=n)
    source.reset(seed=seed, options={"goals": (GOALS * n)[:n]})
    scenes = []
    for i in range(n):
        scene = scene_to_dicts(source.unwrapped.scene, i)
        for scale in (0.5, 0.7, 1.0):
            p = np.array([o["position"] for o in scene]) * scale
            s = np.array([o["size"] for o in scene])
            gaps = np.linalg.norm(p[:, None] - p[None], axis=-1) - (s[:, None] + s[None]) / 2 + 10 * np.eye(3)
            if gaps.min() > 0.01 and (np.linalg.norm(p, axis=1) - s / 2 > 0.05).all():
                break
        scenes.append([dict(o, position=list(q)) for o, q in zip(scene, p, strict=True)])
    return scenes


def sticky_actions(rng: np.random.Generator, previous: np.ndarray, change: float = 0.2) -> np.ndarray:
    """Random actions that each arena keeps for a random number of steps (long pushes into objects and walls)."""
    fresh = rng.random(len(previous)) < change
    return np.where(fresh[:, None], rng.uniform(-1, 1, size=previous.shape), previous)


def vector_and_singles(config: PhysicsConfig, n: int = 32, steps: int = 50):
    """Run the same explicit scenes and actions in a vector env and in N single envs; yields per-step results.

    Blocks of 10 steps alternate sticky random actions and the scripted expert. With Chipmunk's default
    bounding-box tree (``broadphase="tree"``) some arenas of this run leave their single env by 2e-3 to 1.5e-2."""
    goals = (GOALS * n)[:n]
    scenes = crowded_scenes(n, seed=1)
    vec = gym.make_vec(PHYSICS, num_envs=n, physics=config)
    vobs, _ = vec.reset(seed=2, options={"goals": goals, "scenes": scenes})
    singles = [gym.make(PHYSICS, physics=config) for _ in range(n)]
    sobs = [e.reset(seed=3, options={"goal": g, "scene": s})[0] for e, g, s in zip(singles, goals, scenes, strict=True)]
    assert np.array_equal(vobs, np.stack(sobs))
    rng, expert, sticky = np.random.default_rng(1), ScriptedExpert(), np.zeros((n, 3))
    for t in range(steps):
        sticky = sticky_actions(rng, sticky)
        actions = expert.act(vec.unwrapped.playground) if (t // 10) % 2 else sticky
        vstep = vec.step(actions.astype(np.float32))
        held = vec.unwrapped.backend.held.copy()
        sstep = [e.step(a.astype(np.float32)) for e, a in zip(singles, actions, strict=True)]
        yield vstep, sstep, held


@pytest.mark.parametrize("offset", [0.0, 1028.0])
def test_vector_equals_singles_with_the_same_scenes_and_actions(offset):
    held_steps, config = 0, PhysicsConfig(arena_origin_offset=offset)
    for (vobs, vrew, vterm, vtrunc, vinfo), results, held in vector_and_singles(config):
        final = vinfo["final_obs"] if vtrunc.any() else vobs
        sobs = np.stack([r[0] for r in results])
        if offset:  # every arena in one binade: bit-identical
            assert np.array_equal(final, sobs)
        else:  # arena 0 at the world origin: the others round differently, by about 1e-13 per step
            np.testing.assert_allclose(final, sobs, rtol=0, atol=1e-6)
        assert vrew.tolist() == [r[1] for r in results]
        assert vtrunc.tolist() == [r[3] for r in results] and not vterm.any()
        held_steps += int((held >= 0).sum())
    assert vtrunc.all() and held_steps > 50
    descriptions = list(vinfo["descriptions"])
    assert descriptions == [r[4]["descriptions"] for r in results]
    assert any(any(s.startswith("Grow") for s in d["train"] + d["test"]) for d in descriptions)


def assert_layout(obs: np.ndarray, initial: np.ndarray, scene, backend) -> None:
    """The 240 values follow the layout (docs/observation.md, Layout) for this scene and backend state."""
    half = obs.size // 2
    assert obs.shape == (240,) and obs.dtype == np.float32
    frame = obs[:half]
    np.testing.assert_array_equal(obs[half:], frame - initial[:half])
    np.testing.assert_allclose(frame[:2], backend.agent_pos[0], atol=1e-6)
    assert frame[2] == (1.0 if backend.gripper_closed[0] else -1.0)
    for k in range(3):
        block = frame[BODY_SIZE + OBJECT_SIZE * k : BODY_SIZE + OBJECT_SIZE * (k + 1)]
        one_hot = np.zeros(len(V.types_sorted), dtype=np.float32)
        one_hot[scene.type_id[0, k]] = 1.0
        np.testing.assert_array_equal(block[TYPE_SLICE], one_hot)
        np.testing.assert_allclose(block[POS_SLICE], backend.obj_pos[0, k], atol=1e-6)
        assert block[SIZE_INDEX] == np.float32(backend.obj_size[0, k])
        np.testing.assert_allclose(block[RGB_SLICE], scene.rgb[0, k], atol=1e-6)
        assert block[HELD_INDEX] == (1.0 if backend.held[0] == k else -1.0)


def test_same_observation_layout_as_the_kinematic_env():
    actions = random_actions(6, 50)
    actions[:, 2] = 1.0  # gripper closed throughout: walking into objects grasps them in both backends
    first = {}
    for env_id in (KINEMATIC, PHYSICS):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0, options={"scene": CROWDED, "goal": "Grow red cat"})
        assert env.observation_space == gym.make(KINEMATIC).observation_space
        first[env_id] = obs
        initial, u, held = obs, env.unwrapped, False
        assert_layout(obs, initial, u.scene, u.backend)
        for a in actions:
            obs = env.step(a)[0]
            assert env.observation_space.contains(obs)
            assert_layout(obs, initial, u.scene, u.backend)
            assert object_substates(obs[None]).shape == (1, 3, 84)
            held |= bool(u.backend.held[0] >= 0)
        assert held
    assert np.array_equal(first[KINEMATIC], first[PHYSICS])  # same scene, same first observation
