"""Tests of the pymunk backend (PhysicsSim): walls, pushing, grasping, growth, determinism, snapshots, invariants."""

from __future__ import annotations

import copy
import itertools
import pickle

import numpy as np
import pytest

from imagine_phys.envs import physics_invariants as inv
from imagine_phys.envs.backend import Backend
from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.physics_sim import (
    CHIPMUNK_PRIMES,
    HASH_CELLS_PER_ARENA,
    PhysicsSim,
    arena_origins,
    hash_bins,
    hash_table_size,
)
from imagine_phys.scene.arena import AGENT_SIZE, ARENA_HALF_WIDTH
from imagine_phys.scene.kinds import Kind

CFG = PhysicsConfig()
#: Largest overlap tolerated at the end of an env step (about one substep of full-speed diagonal travel).
OVERLAP_BOUND = 0.04
FURN, ANIMAL, PLANT, FOOD, WATER = Kind.FURNITURE, Kind.ANIMAL, Kind.PLANT, Kind.FOOD, Kind.WATER
FAR = [(-0.9, -0.9), (0.9, -0.9), (-0.9, 0.9)]  # parking spots for objects a test does not use


def make(positions, sizes=(0.2, 0.2, 0.2), kinds=(FURN, FURN, FURN), num_arenas: int = 1) -> PhysicsSim:
    """A sim whose arenas all hold the given scene (K = len(positions))."""
    k = len(positions)
    sim = PhysicsSim(num_arenas, num_objects=k)
    n = num_arenas
    sim.reset_arenas(
        np.arange(n),
        np.broadcast_to(np.asarray(positions, dtype=float), (n, k, 2)),
        np.broadcast_to(np.asarray(sizes[:k], dtype=float), (n, k)),
        np.broadcast_to(np.asarray(kinds[:k], dtype=np.int64), (n, k)),
    )
    return sim


def act(sim: PhysicsSim, move, grip: float, arena: int = 0) -> None:
    actions = np.zeros((sim.num_arenas, 3))
    actions[:, 2] = -1.0
    actions[arena] = (*move, grip)
    sim.step(actions)


def go_towards(sim: PhysicsSim, target, grip: float, arena: int = 0) -> None:
    """One step of a proportional controller: full speed until the target is within one step."""
    act(sim, np.clip((np.asarray(target) - sim.agent_pos[arena]) / CFG.move_scale, -1, 1), grip, arena)


def grasp(sim: PhysicsSim, k: int, arena: int = 0, steps: int = 30) -> int:
    """Walk into object k with the gripper closed until it is held; returns the steps used."""
    for t in range(steps):
        go_towards(sim, sim.obj_pos[arena, k], 1.0, arena)
        if sim.held[arena] == k:
            return t + 1
    raise AssertionError(f"object {k} not grasped; held={sim.held[arena]}")


def carry(sim: PhysicsSim, k: int, target, arena: int = 0, steps: int = 60, tol: float = 0.01) -> int:
    """Carry the held object k until its centre is within tol of target; returns the steps used."""
    for t in range(steps):
        offset = sim.obj_pos[arena, k] - sim.agent_pos[arena]
        go_towards(sim, np.asarray(target) - offset, 1.0, arena)
        assert sim.held[arena] == k
        if np.linalg.norm(sim.obj_pos[arena, k] - target) < tol:
            return t + 1
    raise AssertionError(f"object {k} at {sim.obj_pos[arena, k]}, not at {target}")


def overlap(sim: PhysicsSim, a: int, b: int, arena: int = 0) -> float:
    d = np.linalg.norm(sim.obj_pos[arena, a] - sim.obj_pos[arena, b])
    return (sim.obj_size[arena, a] + sim.obj_size[arena, b]) / 2 - d


def state(sim: PhysicsSim, arena: int | slice = slice(None)) -> np.ndarray:
    return np.concatenate(
        [
            sim.agent_pos[arena].ravel(),
            sim.obj_pos[arena].ravel(),
            sim.obj_size[arena].ravel(),
            np.ravel(sim.held[arena]).astype(float),
            np.ravel(sim.gripper_closed[arena]).astype(float),
        ]
    )


DIRECTIONS = [d for d in itertools.product((-1.0, 0.0, 1.0), repeat=2) if d != (0.0, 0.0)]


# ------------------------------------------------------------------------------------------------ basics
def test_implements_backend_protocol():
    sim = PhysicsSim(4)
    backend: Backend = sim
    assert backend.agent_pos.shape == (4, 2) and backend.obj_pos.shape == (4, 3, 2)
    assert backend.obj_size.shape == (4, 3) and backend.held.dtype == np.int64
    assert backend.gripper_closed.dtype == bool
    assert backend.object_contacts().shape == (4, 3, 3)


def test_step_asserts_action_shape():
    sim = PhysicsSim(2)
    with pytest.raises(AssertionError):
        sim.step(np.zeros((3, 3)))
    with pytest.raises(AssertionError):
        sim.step(np.zeros((2, 2)))


def test_reset_validates_shapes():
    sim = PhysicsSim(2)
    with pytest.raises(ValueError):
        sim.reset_arenas(np.array([0]), np.zeros((2, 3, 2)), np.full((1, 3), 0.2), np.zeros((1, 3), np.int64))


def test_free_motion_reaches_commanded_displacement():
    sim = make(FAR)
    moves = []
    for _ in range(5):
        before = sim.agent_pos[0].copy()
        act(sim, (1.0, 0.0), -1.0)
        moves.append(sim.agent_pos[0] - before)
    moves = np.array(moves)
    # The first step lags by one substep (Chipmunk integrates positions with the previous substep's velocity).
    assert moves[0, 0] == pytest.approx(CFG.move_scale * (1 - 1 / CFG.substeps), abs=1e-9)
    np.testing.assert_allclose(moves[1:, 0], CFG.move_scale, atol=1e-9)
    np.testing.assert_allclose(moves[:, 1], 0.0, atol=1e-12)


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_walls_hold_against_a_long_push(direction):
    sim = make([-0.8 * np.asarray(direction) / np.linalg.norm(direction)])  # the one object is parked behind
    limit = ARENA_HALF_WIDTH - AGENT_SIZE / 2
    for _ in range(150):
        act(sim, direction, -1.0)
        assert np.all(np.abs(sim.agent_pos[0]) < ARENA_HALF_WIDTH)
    for axis in range(2):
        if direction[axis]:
            assert direction[axis] * sim.agent_pos[0, axis] == pytest.approx(limit, abs=CFG.collision_slop + 1e-6)


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_walls_hold_a_carried_object(direction):
    sim = make([(0.25, 0.0)], sizes=(0.3,))
    grasp(sim, 0)
    radius = 0.15
    for _ in range(150):
        act(sim, direction, 1.0)
        assert sim.held[0] == 0
        assert np.all(np.abs(sim.agent_pos[0]) < ARENA_HALF_WIDTH)
        assert np.all(np.abs(sim.obj_pos[0, 0]) + radius < ARENA_HALF_WIDTH + OVERLAP_BOUND)
    assert np.all(np.abs(sim.obj_pos[0, 0]) + radius < ARENA_HALF_WIDTH + CFG.collision_slop + 1e-6)


# ------------------------------------------------------------------------------------------------ pushing
def test_pushed_object_moves_and_comes_to_rest():
    sim = make([(0.3, 0.0), *FAR[:2]], sizes=(0.25, 0.2, 0.2))
    for _ in range(4):
        act(sim, (1.0, 0.0), -1.0)
    assert sim.obj_pos[0, 0, 0] > 0.5
    trail = []
    for _ in range(40):
        act(sim, (0.0, 0.0), -1.0)
        trail.append(sim.obj_pos[0, 0].copy())
    trail = np.array(trail)
    slide = trail[-1, 0] - trail[0, 0]
    assert 0.0 < slide < 0.3  # it keeps sliding a little after the push, then stops
    assert np.abs(trail[-1] - trail[-10]).max() < 1e-6
    assert abs(sim.obj_pos[0, 0, 1]) < 1e-9  # a centred push stays on its line


def test_heavy_object_slows_the_agent():
    sim = make([(0.2, 0.0), *FAR[:2]], sizes=(0.34, 0.2, 0.2))
    light = make([(0.2, 0.0), *FAR[:2]], sizes=(0.2, 0.2, 0.2))
    for s in (sim, light):
        for _ in range(3):
            act(s, (1.0, 0.0), -1.0)
    assert sim.agent_pos[0, 0] < light.agent_pos[0, 0]


def test_objects_do_not_overlap_beyond_bound_after_a_collision():
    sim = make([(-0.55, 0.0), (0.1, 0.02), FAR[0]], sizes=(0.3, 0.3, 0.2))
    grasp(sim, 0)
    worst = -np.inf
    for _ in range(30):  # ram object 0 into object 1 at full speed, then keep pushing it against the wall
        act(sim, (1.0, 0.0), 1.0)
        worst = max(worst, overlap(sim, 0, 1))
    assert sim.obj_pos[0, 1, 0] > 0.9  # object 1 was pushed to the wall
    assert worst < OVERLAP_BOUND
    assert overlap(sim, 0, 1) < CFG.collision_slop + 1e-3


# ------------------------------------------------------------------------------------------------ gripper
def test_grasp_attaches_and_release_detaches():
    sim = make([(0.13, 0.0), *FAR[:2]], sizes=(0.2, 0.2, 0.2))  # surface gap 0.005 < contact_margin
    num_constraints = len(sim.space.constraints)
    act(sim, (0.0, 0.0), -1.0)
    assert sim.held[0] == -1 and not sim.gripper_closed[0]  # touching but open: nothing held
    act(sim, (0.0, 0.0), 1.0)
    assert sim.held[0] == 0 and sim.gripper_closed[0]
    assert len(sim.space.constraints) == num_constraints + 1
    offset = sim.obj_pos[0, 0] - sim.agent_pos[0]
    for _ in range(5):
        act(sim, (-1.0, 0.5), 1.0)
    np.testing.assert_allclose(sim.obj_pos[0, 0] - sim.agent_pos[0], offset, atol=2e-3)  # follows rigidly
    act(sim, (0.0, 0.0), -1.0)
    assert sim.held[0] == -1
    assert len(sim.space.constraints) == num_constraints
    released_at = sim.obj_pos[0, 0].copy()
    for _ in range(5):
        act(sim, (0.0, -1.0), -1.0)
    # released: it slides on with its own momentum (≈ speed / -ln(damping) ≈ 0.16) but no longer follows
    assert np.linalg.norm(sim.obj_pos[0, 0] - released_at) < 0.25
    assert np.linalg.norm(sim.obj_pos[0, 0] - sim.agent_pos[0]) > 0.5


def test_grasp_takes_the_nearest_touching_object_and_only_one():
    sim = make([(0.16, 0.0), (-0.13, 0.0), FAR[0]], sizes=(0.25, 0.2, 0.2))  # surface gaps 0.01 and 0.005
    act(sim, (0.0, 0.0), 1.0)
    assert sim.held[0] == 1  # both touch; object 1's surface is nearer
    for _ in range(5):
        act(sim, (1.0, 0.0), 1.0)  # sweeping into object 0 with the gripper closed grasps nothing more
        assert sim.held[0] == 1
    assert len(sim.space.constraints) == sim.num_arenas + 1


def test_closed_gripper_far_from_objects_holds_nothing():
    sim = make(FAR)
    act(sim, (0.0, 0.0), 1.0)
    assert sim.held[0] == -1 and sim.gripper_closed[0]


def test_held_object_is_stopped_by_another_object_on_a_wall():
    sim = make([(0.0, 0.3), (0.0, 0.95), FAR[0]], sizes=(0.25, 0.3, 0.2))
    grasp(sim, 0)
    for _ in range(40):
        act(sim, (0.0, 1.0), 1.0)
    assert sim.held[0] == 0
    # object 1 is against the top wall and object 0 against object 1: both stopped, no overlap beyond the slop
    assert sim.obj_pos[0, 1, 1] == pytest.approx(ARENA_HALF_WIDTH - 0.15, abs=CFG.collision_slop + 1e-3)
    assert overlap(sim, 0, 1) < CFG.collision_slop + 1e-3
    assert sim.obj_pos[0, 0, 1] < ARENA_HALF_WIDTH - 0.3 - 0.125 + 0.01


def test_scripted_controller_grasps_and_carries_anywhere():
    rng = np.random.default_rng(1)
    for trial in range(6):
        sim = make([(0.6, 0.5), (-0.6, -0.5), (-0.7, 0.7)], sizes=(0.2 + 0.02 * trial, 0.2, 0.2))
        grasp(sim, 0)
        radius = sim.obj_size[0, 0] / 2
        target = rng.uniform(-ARENA_HALF_WIDTH + radius + 0.02, ARENA_HALF_WIDTH - radius - 0.02, 2)
        if np.linalg.norm(target - sim.obj_pos[0, 1]) < 0.5 or np.linalg.norm(target - sim.obj_pos[0, 2]) < 0.5:
            continue  # keep the path simple: the controller does not plan around obstacles
        steps = carry(sim, 0, target)
        assert steps <= 30


# ------------------------------------------------------------------------------------------------ growth
def bring_supply_to(kind_target, kind_supply, steps: int = 6) -> tuple[PhysicsSim, int]:
    """Grasp the supply (slot 0) and press it against the target (slot 1) for ``steps`` steps; also returns the
    number of steps that ended with the two in contact."""
    sim = make([(0.35, 0.0), (0.0, 0.6), FAR[0]], sizes=(0.2, 0.22, 0.2), kinds=(kind_supply, kind_target, FURN))
    grasp(sim, 0)
    touching = 0
    for _ in range(steps):
        offset = sim.obj_pos[0, 0] - sim.agent_pos[0]
        go_towards(sim, sim.obj_pos[0, 1] - offset, 1.0)
        touching += int(sim.object_contacts()[0, 0, 1])
    return sim, touching


def test_plant_grows_with_water():
    sim, touching = bring_supply_to(PLANT, WATER)
    assert touching >= 3
    assert sim.obj_size[0, 1] == pytest.approx(CFG.max_size)  # 0.22 + 3 × 0.04, capped


def test_plant_does_not_grow_with_food():
    sim, touching = bring_supply_to(PLANT, FOOD)
    assert touching >= 3
    assert sim.obj_size[0, 1] == pytest.approx(0.22)


@pytest.mark.parametrize("supply", [FOOD, WATER])
def test_animal_grows_with_food_or_water(supply):
    sim, touching = bring_supply_to(ANIMAL, supply)
    assert touching >= 3
    assert sim.obj_size[0, 1] == pytest.approx(CFG.max_size)


@pytest.mark.parametrize("target", [FURN, FOOD, WATER])
def test_furniture_and_supplies_do_not_grow(target):
    sim, touching = bring_supply_to(target, WATER)
    assert touching >= 3
    np.testing.assert_allclose(sim.obj_size[0], [0.2, 0.22, 0.2])


def test_growth_increment_cap_and_mass():
    sim = make([(0.6, 0.0), (0.6 + 0.21, 0.0), FAR[0]], sizes=(0.2, 0.22, 0.2), kinds=(PLANT, WATER, FURN))
    mass0 = sim.object_body(0, 0).mass
    sizes = []
    for _ in range(6):
        act(sim, (0.0, 0.0), -1.0)
        sizes.append(sim.obj_size[0, 0])
    # touching from the start: +0.04 per step while in contact (the plant pushes the water away as it grows)
    assert sizes[0] == pytest.approx(0.24)
    assert max(sizes) <= CFG.max_size
    assert np.all(np.diff(sizes) >= 0)
    size = sim.obj_size[0, 0]
    assert sim.object_body(0, 0).mass == pytest.approx(mass0 * (size / 0.2) ** 2)
    assert sim.object_shape(0, 0).radius == pytest.approx(size / 2)


def test_growth_counts_each_touching_supply_and_caps():
    sim = make([(0.0, 0.3), (-0.245, 0.3), (0.245, 0.3)], sizes=(0.26, 0.22, 0.22), kinds=(ANIMAL, FOOD, WATER))
    act(sim, (0.0, 0.0), -1.0)
    assert sim.obj_size[0, 0] == pytest.approx(0.26 + 2 * CFG.growth_increment)  # two supplies: +0.08
    for _ in range(3):
        act(sim, (0.0, 0.0), -1.0)
    assert sim.obj_size[0, 0] == pytest.approx(CFG.max_size)


def test_object_contacts_is_symmetric_with_false_diagonal():
    sim = make([(0.0, 0.5), (0.2, 0.5), (0.9, -0.9)], sizes=(0.2, 0.2, 0.2))
    c = sim.object_contacts()[0]
    assert c[0, 1] and c[1, 0] and not c[0, 2] and not c.diagonal().any()


# ------------------------------------------------------------------------------------------------ resets
def test_reset_restores_scene_and_releases():
    sim = make([(0.13, 0.0), *FAR[:2]], sizes=(0.2, 0.2, 0.2), kinds=(PLANT, WATER, FURN))
    act(sim, (0.0, 0.0), 1.0)
    for _ in range(5):
        act(sim, (1.0, 1.0), 1.0)
    assert sim.held[0] == 0
    new_pos = np.array([[[0.5, 0.5], [-0.5, 0.5], [0.0, -0.7]]])
    sim.reset_arenas(np.array([0]), new_pos, np.array([[0.25, 0.3, 0.21]]), np.array([[FURN, FURN, FURN]]))
    assert sim.held[0] == -1 and not sim.gripper_closed[0]
    assert len(sim.space.constraints) == 1
    np.testing.assert_array_equal(sim.agent_pos[0], [0.0, 0.0])
    np.testing.assert_allclose(sim.obj_pos[0], new_pos[0], atol=1e-12)
    np.testing.assert_allclose([sim.object_shape(0, k).radius for k in range(3)], [0.125, 0.15, 0.105])
    for body in [sim.agent_body(0), *(sim.object_body(0, k) for k in range(3))]:
        assert body.velocity.length == 0.0 and body.angular_velocity == 0.0
    act(sim, (0.0, 0.0), -1.0)
    np.testing.assert_allclose(sim.obj_pos[0], new_pos[0], atol=1e-12)  # at rest after a reset


# ------------------------------------------------------------------------------------------------ determinism
def random_run(num_arenas: int, steps: int, watched: int = 0, reset_others: bool = False, seed: int = 0):
    """Arena ``watched`` gets its own action/scene stream; the others get a separate one."""
    mine, others = np.random.default_rng(seed), np.random.default_rng(seed + 100)
    sim = PhysicsSim(num_arenas)
    pos, size, kind = inv.random_scenes(others, num_arenas)
    pos[watched], size[watched], kind[watched] = (x[0] for x in inv.random_scenes(mine, 1))
    sim.reset_arenas(np.arange(num_arenas), pos, size, kind)
    actions = np.zeros((num_arenas, 3))
    own = np.zeros((1, 3))
    trajectory = []
    for t in range(steps):
        actions = inv.random_actions(others, actions, 0.25)
        own = inv.random_actions(mine, own, 0.25)
        actions[watched] = own[0]
        sim.step(actions)
        trajectory.append(state(sim, watched))
        if t % 50 == 49:
            sim.reset_arenas(np.array([watched]), *inv.random_scenes(mine, 1))
        if reset_others and t % 7 == 3:
            ids = np.array([i for i in range(num_arenas) if i != watched and others.random() < 0.5], dtype=np.intp)
            sim.reset_arenas(ids, *inv.random_scenes(others, len(ids)))
    return np.array(trajectory), sim


def test_same_inputs_give_identical_trajectories():
    a, _ = random_run(8, 300)
    b, _ = random_run(8, 300)
    np.testing.assert_array_equal(a, b)


def test_arena_trajectory_independent_of_n_and_other_resets():
    alone, _ = random_run(4, 600, watched=3)
    assert (alone[:, -2] >= 0).any()  # the watched arena did grasp something
    crowded, _ = random_run(40, 600, watched=3, reset_others=True)
    np.testing.assert_array_equal(alone, crowded)


@pytest.mark.parametrize("offset", [0.0, 1028.0])
def test_every_arena_of_many_is_a_lone_arena(offset):
    """Arena i of 24 (random scenes, long random pushes) against the same scene alone in a 1-arena sim at the
    origin: bit-identical when every arena lies in one binade, within rounding of the origins otherwise."""
    config = PhysicsConfig(arena_origin_offset=offset)
    n, steps = 24, 200
    rng = np.random.default_rng(0)
    scene = inv.random_scenes(rng, n)
    actions = [np.zeros((n, 3))]
    for _ in range(steps):
        actions.append(inv.random_actions(rng, actions[-1], 0.25))
    many = PhysicsSim(n, config=config)
    many.reset_arenas(np.arange(n), *scene)
    crowd = []
    for a in actions[1:]:
        many.step(a)
        crowd.append(np.stack([state(many, i) for i in range(n)]))
    lone = [PhysicsSim(1, config=config) for _ in range(n)]
    for i, sim in enumerate(lone):
        sim.reset_arenas(np.array([0]), *(x[i : i + 1] for x in scene))
    alone = []
    for a in actions[1:]:
        for i, sim in enumerate(lone):
            sim.step(a[i : i + 1])
        alone.append(np.stack([state(sim) for sim in lone]))
    if offset:
        np.testing.assert_array_equal(np.array(alone), np.array(crowd))
    else:
        np.testing.assert_allclose(np.array(alone), np.array(crowd), rtol=0, atol=1e-8)
    assert sum((sim.held >= 0).sum() for sim in lone) > 0


def test_hash_table_keeps_each_arenas_cells_apart():
    for offset in (0.0, 1028.0):
        config = PhysicsConfig(arena_origin_offset=offset)
        for n in (1, 3, 64, 256, 1000):
            origins = arena_origins(n, config)
            size = hash_table_size(origins, config)
            assert size in CHIPMUNK_PRIMES and size >= HASH_CELLS_PER_ARENA * n
            cells = np.floor(origins / config.hash_cell).astype(np.int64)  # centres sit on cell corners
            bins = [hash_bins(cells[:, 0] - dx, cells[:, 1] - dy, size) for dx in (0, 1) for dy in (0, 1)]
            bins = np.sort(np.stack(bins, axis=1), axis=1)
            assert (np.diff(bins, axis=1) > 0).all()


def test_layout_options_are_checked():
    with pytest.raises(ValueError, match="broadphase"):
        PhysicsConfig(broadphase="sweep")
    with pytest.raises(ValueError, match="multiple"):
        PhysicsConfig(arena_origin_offset=1.0)
    with pytest.raises(ValueError, match="binade"):
        PhysicsSim(1, config=PhysicsConfig(arena_origin_offset=4.0))
    sim = PhysicsSim(2, config=PhysicsConfig(arena_origin_offset=1028.0))
    np.testing.assert_array_equal(sim.origins, [[1028.0, 1028.0], [1036.0, 1028.0]])
    np.testing.assert_array_equal(sim.agent_pos, 0.0)  # public positions stay in arena coordinates


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_pickled_sim_continues_identically(how):
    rng = np.random.default_rng(7)
    sim = PhysicsSim(6)
    sim.reset_arenas(np.arange(6), *inv.random_scenes(rng, 6))
    actions = np.zeros((6, 3))
    for _ in range(100):
        actions = inv.random_actions(rng, actions, 0.25)
        sim.step(actions)
    copy_ = pickle.loads(pickle.dumps(sim)) if how == "pickle" else copy.deepcopy(sim)
    np.testing.assert_array_equal(state(copy_), state(sim))
    assert copy_.space is not sim.space and copy_.config == sim.config
    for _ in range(150):
        actions = inv.random_actions(rng, actions, 0.25)
        sim.step(actions)
        copy_.step(actions)
        np.testing.assert_array_equal(state(copy_), state(sim))


def test_snapshot_restore_continues_identically():
    rng = np.random.default_rng(5)
    sim = PhysicsSim(6)
    sim.reset_arenas(np.arange(6), *inv.random_scenes(rng, 6))
    actions = np.zeros((6, 3))
    for _ in range(120):
        actions = inv.random_actions(rng, actions, 0.25)
        sim.step(actions)
    data = sim.snapshot()
    copy = PhysicsSim.from_snapshot(data)
    in_place = PhysicsSim(6)
    in_place.restore(data)
    np.testing.assert_array_equal(state(copy), state(sim))
    for _ in range(150):
        actions = inv.random_actions(rng, actions, 0.25)
        for s in (sim, copy, in_place):
            s.step(actions)
        np.testing.assert_array_equal(state(copy), state(sim))
        np.testing.assert_array_equal(state(in_place), state(sim))
    with pytest.raises(ValueError):
        PhysicsSim(5).restore(data)


# ------------------------------------------------------------------------------------------------ invariants
def test_random_action_invariants_20k_steps():
    figures = inv.run(20_000, num_arenas=40, seed=3)
    assert figures["nan_count"] == 0
    assert figures["max_abs_pos"] <= ARENA_HALF_WIDTH
    assert figures["max_penetration"] < inv.PENETRATION_BOUND
    assert figures["held_bookkeeping_errors"] == 0
    assert figures["size_min"] >= 0.2 and figures["size_max"] <= CFG.max_size + 1e-12
    assert figures["grasp_events"] > 0 and figures["growth_events"] > 0
    assert figures["ok"]
