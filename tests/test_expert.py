"""The scripted expert achieves every kind of achievable goal (it proves G_A is achievable)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import imagine_phys  # noqa: F401
from grammar.descriptions import zones_of
from grammar.goals import achievable_goals
from grammar.vocabulary import DEFAULT_VOCABULARY as V
from imagine_phys.expert import ScriptedExpert, zone_points

KINEMATIC = "ImaginePhys/PlaygroundKinematic-v0"
PHYSICS = "ImaginePhys/PlaygroundPhysics-v0"


def final_descriptions(goals, seed=0, noise=0.0, scenes=None, env_id=KINEMATIC):
    env = gym.make_vec(env_id, num_envs=len(goals))
    options = {"goals": goals} if scenes is None else {"goals": goals, "scenes": scenes}
    env.reset(seed=seed, options=options)
    expert, rng = ScriptedExpert(noise=noise), np.random.default_rng(seed)
    for _ in range(50):
        *_, truncated, info = env.step(expert.act(env.unwrapped.playground, rng))
    assert truncated.all()
    return [d["train"] + d["test"] for d in info["descriptions"]]


def success(goals, **kwargs):
    return np.array([g in said for g, said in zip(goals, final_descriptions(goals, **kwargs), strict=True)])


def test_zone_points_lie_in_their_zones():
    for zone, point in zip(V.zones, zone_points(), strict=True):
        assert zone in zones_of(*point)


def test_every_achievable_goal_once():
    goals = [str(g) for g in achievable_goals()]
    ok = success(goals, seed=1)
    assert ok.all(), [g for g, s in zip(goals, ok, strict=True) if not s]


def test_random_pairs_from_g_a():
    rng = np.random.default_rng(2)
    goals = [str(g) for g in achievable_goals()]
    chosen = [goals[i] for i in rng.integers(0, len(goals), size=400)]
    assert success(chosen, seed=2).mean() >= 0.99


def test_grow_a_plant_picks_water_over_food():
    scene = [
        {"type": "rose", "rgb": [0.9, 0.1, 0.1], "size": 0.22, "position": [0.8, 0.8]},
        {"type": "food", "rgb": [0.1, 0.2, 0.9], "size": 0.25, "position": [0.1, 0.3]},  # nearer, but useless
        {"type": "water", "rgb": [0.1, 0.8, 0.1], "size": 0.25, "position": [-0.8, -0.7]},
    ]
    said = final_descriptions(["Grow red rose"], scenes=[scene])[0]
    assert "Grow red rose" in said and "Grasp green water" in said


def test_release_a_wrong_object_first():
    scene = [
        {"type": "lamp", "rgb": [0.9, 0.1, 0.1], "size": 0.25, "position": [0.05, 0.0]},
        {"type": "dog", "rgb": [0.1, 0.2, 0.9], "size": 0.25, "position": [0.7, 0.7]},
        {"type": "sofa", "rgb": [0.1, 0.8, 0.1], "size": 0.25, "position": [-0.7, -0.7]},
    ]
    env = gym.make_vec(KINEMATIC, num_envs=1)
    env.reset(seed=0, options={"goal": "Grasp blue dog", "scene": scene})
    env.step(np.array([[0.0, 0.0, 1.0]], dtype=np.float32))  # grab the lamp on purpose
    assert env.unwrapped.backend.held[0] == 0
    expert = ScriptedExpert()
    for _ in range(49):
        *_, info = env.step(expert.act(env.unwrapped.playground))
    assert "Grasp blue dog" in info["descriptions"][0]["train"]


def test_noise_keeps_most_goals_reachable():
    rng = np.random.default_rng(3)
    goals = [str(g) for g in achievable_goals()]
    chosen = [goals[i] for i in rng.integers(0, len(goals), size=300)]
    rate = success(chosen, seed=3, noise=0.3).mean()
    assert rate >= 0.9


def test_no_goal_means_standing_still():
    env = gym.make_vec(KINEMATIC, num_envs=2)
    env.reset(seed=0)
    actions = ScriptedExpert().act(env.unwrapped.playground)
    assert np.array_equal(actions, [[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])


# ------------------------------------------------------------------------------------------------ physics
def test_physics_random_pairs_per_predicate():
    rng = np.random.default_rng(4)
    goals = [str(g) for g in achievable_goals()]
    chosen = [goals[i] for i in rng.integers(0, len(goals), size=600)]
    ok = success(chosen, seed=4, env_id=PHYSICS)
    predicates = np.array([g.split()[0] for g in chosen])
    for predicate in ("Go", "Grasp", "Grow"):
        assert ok[predicates == predicate].mean() >= 0.97, predicate


def run_physics(goal, scene, steps=50):
    """One physics episode of the expert; returns the env and the per-step (agent, objects, held) states."""
    env = gym.make_vec(PHYSICS, num_envs=1)
    env.reset(seed=0, options={"goal": goal, "scene": scene})
    b, expert, trace = env.unwrapped.backend, ScriptedExpert(), []
    for _ in range(steps - 1):
        env.step(expert.act(env.unwrapped.playground))
        trace.append((b.agent_pos[0].copy(), b.obj_pos[0].copy(), int(b.held[0]), b.obj_size[0].copy()))
    return env, trace


def test_physics_supply_is_grasped_from_behind_and_leads():
    # the agent starts between the water and the rose: grasped from the near side, the carried water would trail
    # behind the agent, which would push the rose away
    scene = [
        {"type": "rose", "rgb": [0.9, 0.1, 0.1], "size": 0.25, "position": [-0.6, 0.0]},
        {"type": "water", "rgb": [0.1, 0.2, 0.9], "size": 0.25, "position": [0.5, 0.0]},
        {"type": "lamp", "rgb": [0.1, 0.8, 0.1], "size": 0.25, "position": [0.0, 0.9]},
    ]
    _, trace = run_physics("Grow red rose", scene)
    grown = next(t for t, (*_, size) in enumerate(trace) if size[0] > 0.25 + 1e-3)
    agent, objects, held, _ = trace[grown]
    assert held == 1 and objects[1, 0] < agent[0]  # the water leads, the agent trails behind it
    first_grasp = next(t for t, (_, _, h, _) in enumerate(trace) if h == 1)
    assert trace[first_grasp][0][0] > trace[first_grasp][1][1, 0]  # grasped from the far side (x > water's x)
    assert np.linalg.norm(objects[0] - scene[0]["position"]) < 0.05  # the rose was not pushed away


def test_physics_goes_round_other_objects():
    # the lamp stands on the straight line from the agent to the water
    scene = [
        {"type": "cat", "rgb": [0.9, 0.1, 0.1], "size": 0.25, "position": [0.8, 0.7]},
        {"type": "water", "rgb": [0.1, 0.2, 0.9], "size": 0.22, "position": [0.8, 0.0]},
        {"type": "lamp", "rgb": [0.1, 0.8, 0.1], "size": 0.3, "position": [0.4, 0.0]},
    ]
    _, trace = run_physics("Grow red cat", scene)
    assert trace[-1][3][0] > 0.25 + 1e-3
    lamp_moves = [np.linalg.norm(objects[2] - scene[2]["position"]) for _, objects, _, _ in trace]
    assert max(lamp_moves) < 1e-9  # never touched


def test_kinematic_actions_are_unchanged_by_the_physics_mode():
    env = gym.make_vec(KINEMATIC, num_envs=64)
    rng = np.random.default_rng(0)
    goals = [str(g) for g in achievable_goals()]
    env.reset(seed=0, options={"goals": [goals[i] for i in rng.integers(0, len(goals), size=64)]})
    expert, pg = ScriptedExpert(), env.unwrapped.playground
    b, g = pg.backend, pg.goals
    for _ in range(20):
        args = (b.agent_pos, b.obj_pos, b.obj_size, b.held, pg.scene.kind, g.predicate, g.match, g.zone,
                b.object_contacts())
        actions = expert.act(pg)
        assert np.array_equal(actions, expert.actions(*args, solid=False))
        env.step(actions)
