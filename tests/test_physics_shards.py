"""Blocks of arenas in separate pymunk Spaces, stepped by threads: the results are those of one Space, one thread.

Every comparison is bit-for-bit (``np.array_equal``) over seeded random-action runs whose arenas grasp, carry,
release and grow, with arenas reset in the middle (docs/physics.md, Many arenas, in blocks of Spaces).
"""

from __future__ import annotations

import copy
import pickle
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import imagine_phys  # noqa: F401  (registers the envs)
from imagine_phys.envs import physics_invariants as inv
from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.physics_sim import PhysicsSim, available_cpus, worker_threads
from imagine_phys.envs.registry import ENVS

N, STEPS = 10, 240
ONE_SPACE = PhysicsConfig()  # 128 arenas per Space: the N arenas in one
BLOCKS = PhysicsConfig(arenas_per_space=3)  # blocks of 3, 3, 3 and 1 arenas
PHYSICS_ENV = next(e.id for e in ENVS if e.backend == "physics")


def state(sim: PhysicsSim) -> np.ndarray:
    """Everything public, (N, ·): agent, objects, sizes, kinds, held slot, gripper."""
    n = sim.num_arenas
    return np.concatenate([sim.agent_pos, sim.obj_pos.reshape(n, -1), sim.obj_size, sim.obj_kind,
                           sim.held[:, None], sim.gripper_closed[:, None]], axis=1)


def inputs(seed: int, n: int = N, steps: int = STEPS) -> tuple[tuple[np.ndarray, ...], list[np.ndarray], dict]:
    """A scene per arena, the actions of every step and the resets: {step: (ids, scenes)}, ids across blocks."""
    rng = np.random.default_rng(seed)
    scene = inv.random_scenes(rng, n)
    actions, a = [], np.zeros((n, 3))
    for _ in range(steps):
        a = inv.random_actions(rng, a, 0.25)
        actions.append(a)
    resets = {}
    for t in range(29, steps, 37):
        ids = rng.permutation(n)[: rng.integers(1, n // 2 + 1)]  # in no particular order, from any blocks
        resets[t] = (ids, inv.random_scenes(rng, len(ids)))
    return scene, actions, resets


def run(config: PhysicsConfig, seed: int = 0, snapshot_at: int | None = None) -> tuple[np.ndarray, PhysicsSim]:
    """(steps, N, ·) states of a seeded run (a snapshot after step ``snapshot_at``: an event of the run)."""
    scene, actions, resets = inputs(seed)
    sim = PhysicsSim(N, config=config)
    sim.reset_arenas(np.arange(N), *scene)
    out = []
    for t, a in enumerate(actions):
        sim.step(a)
        out.append(state(sim))
        if t in resets:
            sim.reset_arenas(resets[t][0], *resets[t][1])
        if t == snapshot_at:
            sim.snapshot()
    return np.array(out), sim


@pytest.fixture(scope="module")
def one_space() -> np.ndarray:
    trajectory, sim = run(ONE_SPACE)
    assert len(sim.spaces) == 1 and sim.threads == 1
    held = trajectory[:, :, -2]
    assert (held >= 0).any() and ((held[1:] < 0) & (held[:-1] >= 0)).any()  # grasps and releases
    sizes = trajectory[:, :, 2 + 6 : 2 + 9]
    assert (np.diff(sizes, axis=0) > 0).any()  # growth
    return trajectory


# ------------------------------------------------------------------------------------------------ identity
@pytest.mark.parametrize(
    "config",
    [BLOCKS, replace(BLOCKS, threads=2), replace(BLOCKS, threads=3), replace(BLOCKS, threads=0),
     PhysicsConfig(arenas_per_space=1, threads=2), PhysicsConfig(threads=2)],
    ids=["blocks-of-3", "blocks-of-3-threads-2", "blocks-of-3-threads-3", "blocks-of-3-threads-auto",
         "one-arena-per-space-threads-2", "one-space-threads-2"],
)
def test_blocks_and_threads_give_the_one_space_trajectory(one_space: np.ndarray, config: PhysicsConfig) -> None:
    trajectory, sim = run(config)
    assert len(sim.spaces) == -(-N // config.arenas_per_space)
    assert sim.threads == worker_threads(config, len(sim.spaces))
    assert np.array_equal(trajectory, one_space)


def test_blocks_at_an_offset_origin_match_one_space_and_lone_arenas() -> None:
    """At ``arena_origin_offset=1028`` every arena of every block is also bit-identical to a lone arena."""
    offset = PhysicsConfig(arena_origin_offset=1028.0)
    blocks, _ = run(replace(offset, arenas_per_space=3, threads=2), seed=1)
    single, _ = run(offset, seed=1)
    assert np.array_equal(blocks, single)
    scene, actions, resets = inputs(1)
    for i in (0, 4, 9):  # first arena of the first block, middle of the second, alone in the last
        lone = PhysicsSim(1, config=offset)
        lone.reset_arenas(np.array([0]), *(x[i : i + 1] for x in scene))
        alone = []
        for t, a in enumerate(actions):
            lone.step(a[i : i + 1])
            alone.append(state(lone)[0])
            if t in resets and i in resets[t][0]:
                j = int(np.flatnonzero(resets[t][0] == i)[0])
                lone.reset_arenas(np.array([0]), *(x[j : j + 1] for x in resets[t][1]))
        assert np.array_equal(np.array(alone), blocks[:, i]), f"arena {i}"


def test_threads_do_not_change_the_tree_broadphase() -> None:
    """With the tree, blocks change results (each tree holds its block), threads do not."""
    tree = PhysicsConfig(broadphase="tree", arenas_per_space=3)
    one, _ = run(tree, seed=2)
    two, _ = run(replace(tree, threads=2), seed=2)
    assert np.array_equal(one, two)


def test_reset_of_some_arenas_across_blocks(one_space: np.ndarray) -> None:
    """Resets of arenas from several blocks at once, in any order, leave the other arenas as they were."""
    _, sim = run(BLOCKS)
    reference, _ = run(ONE_SPACE)
    assert np.array_equal(reference, one_space)
    before = state(sim)
    ids = np.array([9, 2, 4])  # blocks 3, 0 and 1
    rng = np.random.default_rng(3)
    pos, size, kind = inv.random_scenes(rng, 3)
    sim.reset_arenas(ids, pos, size, kind)
    others = np.setdiff1d(np.arange(N), ids)
    assert np.array_equal(state(sim)[others], before[others])
    np.testing.assert_array_equal(sim.agent_pos[ids], 0.0)
    np.testing.assert_allclose(sim.obj_pos[ids], pos, atol=1e-12)
    assert np.array_equal(sim.obj_size[ids], size) and np.array_equal(sim.obj_kind[ids], kind)
    assert (sim.held[ids] == -1).all() and not sim.gripper_closed[ids].any()
    assert all(sim.grasp_joint(int(i)) is None for i in ids)
    joints = sim.grasp_joints()
    assert len(joints) == N and all((j is not None) == (h >= 0) for j, h in zip(joints, sim.held, strict=True))


# ------------------------------------------------------------------------------------------------ snapshots
def test_snapshot_restore_continue_identically_with_blocks() -> None:
    """A snapshot of a threaded run of 4 blocks: the run continues as the one-Space run with the same snapshot,
    and copies restored from it (into blocks, or into a one-Space sim) continue with it."""
    snap_at = 100
    reference, _ = run(ONE_SPACE, snapshot_at=snap_at)
    scene, actions, resets = inputs(0)
    sim = PhysicsSim(N, config=replace(BLOCKS, threads=2))
    sim.reset_arenas(np.arange(N), *scene)
    copies: list[PhysicsSim] = []
    for t, a in enumerate(actions):
        for s in (sim, *copies):
            s.step(a)
            assert np.array_equal(state(s), reference[t]), t
            if t in resets:
                s.reset_arenas(resets[t][0], *resets[t][1])
        if t == snap_at:
            data = sim.snapshot()
            in_place = PhysicsSim(N, config=ONE_SPACE)
            in_place.restore(data)  # the snapshot's config comes with it
            copies = [PhysicsSim.from_snapshot(data), in_place]
            assert all(len(c.spaces) == 4 and c.threads == 2 for c in copies)
    with pytest.raises(ValueError, match="N=10"):
        PhysicsSim(9).restore(data)


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_pickled_sim_of_blocks_continues_identically(how: str) -> None:
    scene, actions, _ = inputs(4)
    sim = PhysicsSim(N, config=replace(BLOCKS, threads=2))
    sim.reset_arenas(np.arange(N), *scene)
    for a in actions[:120]:
        sim.step(a)
    twin = pickle.loads(pickle.dumps(sim)) if how == "pickle" else copy.deepcopy(sim)
    assert twin.threads == 2 and twin.config == sim.config
    assert all(a is not b for a, b in zip(twin.spaces, sim.spaces, strict=True))
    assert np.array_equal(state(twin), state(sim))
    held = 0
    for a in actions[120:]:
        sim.step(a)
        twin.step(a)
        assert np.array_equal(state(twin), state(sim))
        held += int((sim.held >= 0).sum())
    assert held > 0


# ------------------------------------------------------------------------------------------------ the env
def test_vector_env_with_threads_gives_the_same_observations() -> None:
    """``make_vec`` takes the blocks and threads in its physics config; observations, rewards and autoresets
    are those of the default env."""
    n, steps = 7, 120
    envs = [gym.make_vec(PHYSICS_ENV, num_envs=n, physics=config)
            for config in (None, PhysicsConfig(arenas_per_space=2, threads=2))]
    assert envs[1].unwrapped.backend.threads == 2 and len(envs[1].unwrapped.backend.spaces) == 4
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, size=(steps, n, 3)).astype(np.float32)
    first = [env.reset(seed=3)[0] for env in envs]
    assert np.array_equal(first[0], first[1])
    for a in actions:  # 120 steps: two autoresets of every arena
        out = [env.step(a) for env in envs]
        assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    for env in envs:
        env.close()
    assert envs[1].unwrapped.backend.threads == 1  # the pool is stopped


# ------------------------------------------------------------------------------------------------ the API
def test_blocks_spaces_and_body_rows() -> None:
    sim = PhysicsSim(N, config=BLOCKS)
    assert [(b.start, b.stop) for b in sim.blocks] == [(0, 3), (3, 6), (6, 9), (9, 10)]
    assert sim.block_of(9) is sim.blocks[3] and sim.arena_space(4).space is sim.spaces[1]
    with pytest.raises(ValueError, match="4 Spaces"):
        _ = sim.space
    with pytest.raises(IndexError):
        sim.block_of(N)
    for i in (0, 5, 9):  # rows of body_poses, in world coordinates, match the public positions
        origin = sim.origins[i]
        np.testing.assert_allclose(sim.body_poses[sim.body_row(sim.agent_body(i)), 1:] - origin, sim.agent_pos[i])
        for k in range(sim.num_objects):
            row = sim.body_row(sim.object_body(i, k))
            np.testing.assert_allclose(sim.body_poses[row, 1:] - origin, sim.obj_pos[i, k])
        view = sim.arena_space(i)
        local = view.body_row(sim.object_body(i, 0))
        np.testing.assert_array_equal(view.body_poses[local], sim.body_poses[sim.body_row(sim.object_body(i, 0))])
    assert not sim.body_poses.flags.writeable


def test_space_revision_follows_every_block_and_rebuilds() -> None:
    sim = PhysicsSim(N, config=BLOCKS)
    pos = np.broadcast_to(np.array([[0.13, 0.0], [-0.9, -0.9], [0.9, 0.9]]), (N, 3, 2))
    sim.reset_arenas(np.arange(N), pos, np.full((N, 3), 0.2), np.zeros((N, 3), dtype=np.int64))
    revision, arena_9 = sim.space_revision, sim.arena_space(9).space_revision
    actions = np.zeros((N, 3))
    actions[:, 2] = -1.0
    actions[9, 2] = 1.0  # only arena 9, alone in the last block, grasps
    sim.step(actions)
    assert sim.held[9] == 0 and (sim.held[:9] == -1).all()
    assert sim.space_revision > revision and sim.arena_space(9).space_revision > arena_9
    assert sim.arena_space(0).space_revision == revision  # the first block did not change
    before = sim.space_revision
    sim.snapshot()
    assert all(sim.arena_space(i).space_revision > before for i in (0, 9))
    assert sim.space_revision > before and sim.grasp_joint(9) is not None


def test_bad_block_and_thread_settings_are_refused() -> None:
    for name, value in (("arenas_per_space", 0), ("arenas_per_space", -3), ("arenas_per_space", 2.5),
                        ("arenas_per_space", True), ("threads", -1), ("threads", 1.5), ("threads", "2")):
        with pytest.raises(ValueError, match=f"PhysicsConfig.{name} must be an int"):
            PhysicsConfig(**{name: value})
    assert PhysicsConfig(arenas_per_space=np.int64(4)).arenas_per_space == 4


def test_worker_threads_are_capped_by_the_blocks() -> None:
    assert worker_threads(PhysicsConfig(threads=8), 3) == 3
    assert worker_threads(PhysicsConfig(threads=1), 16) == 1
    assert worker_threads(PhysicsConfig(threads=0), 64) == min(available_cpus(), 64)
    sim = PhysicsSim(4, config=PhysicsConfig(arenas_per_space=2, threads=4))
    assert sim.threads == 2
    sim.close()
    assert sim.threads == 1
    sim.step(np.zeros((4, 3)))  # still steps, in the calling thread


def test_an_error_in_a_block_reaches_the_caller_after_every_block_stepped(monkeypatch: pytest.MonkeyPatch) -> None:
    sim = PhysicsSim(N, config=replace(BLOCKS, threads=2))
    stepped = []
    for b, block in enumerate(sim.blocks):
        def step(actions: np.ndarray, b: int = b, real=block.step) -> None:
            stepped.append(b)
            if b == 1:
                raise RuntimeError("block 1 failed")
            real(actions)

        monkeypatch.setattr(block, "step", step)
    with pytest.raises(RuntimeError, match="block 1 failed"):
        sim.step(np.zeros((N, 3)))
    assert sorted(stepped) == [0, 1, 2, 3]
