"""Random-action invariant checks of the pymunk backend (PhysicsSim), for tests and ``scripts/physics_invariants.py``.

Random scenes (3 objects, sizes U(0.2, 0.3), centres U(-1, 1)² at least 0.3 apart, random kinds), random actions
with a random gripper, held for a random number of steps so that the agent also makes long full-speed pushes into
walls and corners, and staggered resets (each arena every ``episode`` steps, at its own phase). After every env
step :func:`run` checks: no NaN, every body inside its arena, overlaps below a bound, at most one held object (and
the joint exists), sizes within [initial minimum, max_size], and returns the figures (``figures["ok"]``: all hold).
"""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import Any

import numpy as np

from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.physics_sim import PhysicsSim
from imagine_phys.scene.kinds import Kind

#: Largest allowed overlap between two bodies, or a body and a wall, as the solver leaves it after an env step.
#: Contacts are discrete: a body can enter another (or a wall) by up to one substep of travel before the contact
#: exists, which at full diagonal speed is √2 · 0.15 / 8 ≈ 0.027 with the default 8 substeps, plus the slop. The
#: worst case seen is the agent ramming an object wedged in a corner. The solver then removes the overlap over the
#: next substeps (``PhysicsConfig.overlap_correction``).
PENETRATION_BOUND = 0.04
#: Scenes may start with the agent inside an object (objects are not kept away from the agent's start, as in the
#: original); agent–object overlaps in the first steps after a reset are reported apart, not checked against the bound.
SETTLE_STEPS = 5


def random_scenes(rng: np.random.Generator, m: int, k: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``m`` scenes: positions (m, k, 2) U(-1, 1)² rejection-sampled ≥ 0.3 apart, sizes U(0.2, 0.3), kinds."""
    pos = np.empty((m, k, 2))
    for a in range(m):
        while True:
            p = rng.uniform(-1.0, 1.0, (k, 2))
            gaps = np.linalg.norm(p[:, None] - p[None], axis=-1) + 10 * np.eye(k)
            if gaps.min() >= 0.3:
                break
        pos[a] = p
    return pos, rng.uniform(0.2, 0.3, (m, k)), rng.integers(0, len(Kind), (m, k))


def overlaps(sim: PhysicsSim, sizes: np.ndarray, settled: np.ndarray | None = None) -> dict[str, float]:
    """Largest overlap per contact type, with object diameters ``sizes`` (N, K); agent–object overlaps only over
    arenas where ``settled`` (N,) is True."""
    cfg = sim.config
    k = sim.num_objects
    d = np.linalg.norm(sim.obj_pos[:, :, None] - sim.obj_pos[:, None], axis=-1)
    obj_obj = (sizes[:, :, None] + sizes[:, None]) / 2 - d
    obj_obj[:, np.arange(k), np.arange(k)] = -np.inf
    da = np.linalg.norm(sim.obj_pos - sim.agent_pos[:, None], axis=-1)
    agent_obj = (sizes + cfg.agent_size) / 2 - da
    held = sim.held >= 0
    agent_obj[np.flatnonzero(held), sim.held[held]] = -np.inf  # collisions with the held object are off by design
    if settled is not None:
        agent_obj[~settled] = -np.inf
    wall_obj = np.abs(sim.obj_pos).max(-1) + sizes / 2 - cfg.arena_half_width
    wall_agent = np.abs(sim.agent_pos).max(-1) + cfg.agent_size / 2 - cfg.arena_half_width
    return {
        "object_object": float(obj_obj.max()),
        "agent_object": float(agent_obj.max()),
        "object_wall": float(wall_obj.max()),
        "agent_wall": float(wall_agent.max()),
    }


def random_actions(rng: np.random.Generator, prev: np.ndarray, p_change: float) -> np.ndarray:
    """Keep each arena's previous action with probability 1 - p_change, else draw a new one: uniform in [-1, 1]³
    half the time, a full-speed corner of the cube otherwise."""
    n = len(prev)
    change = rng.random(n) < p_change
    uniform = rng.uniform(-1.0, 1.0, (n, 3))
    corner = rng.choice([-1.0, 1.0], (n, 3))
    fresh = np.where((rng.random(n) < 0.5)[:, None], uniform, corner)
    return np.where(change[:, None], fresh, prev)


def run(
    steps: int,
    num_arenas: int = 256,
    episode: int = 50,
    seed: int = 0,
    config: PhysicsConfig | None = None,
    p_change: float = 0.25,
) -> dict[str, Any]:
    """Run ``steps`` env-steps in total (over ``num_arenas`` arenas) and return the figures."""
    cfg = config if config is not None else PhysicsConfig()
    rng = np.random.default_rng(seed)
    sim = PhysicsSim(num_arenas, 3, cfg)
    pos, size, kind = random_scenes(rng, num_arenas)
    sim.reset_arenas(np.arange(num_arenas), pos, size, kind)
    initial_min = sim.obj_size.min()
    phase = rng.integers(0, episode, num_arenas)
    actions = np.zeros((num_arenas, 3))
    worst = dict.fromkeys(("object_object", "agent_object", "object_wall", "agent_wall"), -np.inf)
    worst_with_growth = worst_settling = -np.inf
    since_reset = np.zeros(num_arenas, dtype=np.int64)
    nan_count = max_abs = 0.0
    size_lo, size_hi = np.inf, -np.inf
    held_steps = grow_events = grasp_events = resets = 0
    bad_held = 0
    iters = max(1, steps // num_arenas)
    t0 = time.perf_counter()
    for t in range(iters):
        actions = random_actions(rng, actions, p_change)
        sizes_in_step = sim.obj_size.copy()  # what the solver simulates during this step
        held_before = sim.held.copy()
        sim.step(actions)
        nan_count += int(np.isnan(sim.agent_pos).sum() + np.isnan(sim.obj_pos).sum() + np.isnan(sim.obj_size).sum())
        since_reset += 1
        settled = since_reset > SETTLE_STEPS
        for key, value in overlaps(sim, sizes_in_step, settled).items():
            worst[key] = max(worst[key], value)
        worst_settling = max(worst_settling, overlaps(sim, sizes_in_step, ~settled)["agent_object"])
        worst_with_growth = max(worst_with_growth, overlaps(sim, sim.obj_size)["object_object"])
        max_abs = max(max_abs, float(np.abs(sim.agent_pos).max()), float(np.abs(sim.obj_pos).max()))
        size_lo = min(size_lo, float(sim.obj_size.min()))
        size_hi = max(size_hi, float(sim.obj_size.max()))
        held = sim.held >= 0
        held_steps += int(held.sum())
        grasp_events += int((held & (held_before < 0)).sum())
        grow_events += int((sim.obj_size > sizes_in_step).sum())
        joints = np.array([j is not None for j in sim.grasp_joints()])
        bad_held += int((joints != held).sum() + (sim.held >= sim.num_objects).sum())
        due = np.flatnonzero((t + phase) % episode == episode - 1)
        if len(due):
            pos, size, kind = random_scenes(rng, len(due))
            sim.reset_arenas(due, pos, size, kind)
            since_reset[due] = 0
            initial_min = min(initial_min, size.min())
            resets += len(due)
    elapsed = time.perf_counter() - t0
    env_steps = iters * num_arenas
    penetration = max(worst.values())
    figures = {
        "env_steps": env_steps,
        "num_arenas": num_arenas,
        "seed": seed,
        "seconds": round(elapsed, 2),
        "env_steps_per_s": round(env_steps / elapsed),
        "nan_count": int(nan_count),
        "max_abs_pos": max_abs,
        "max_penetration": penetration,
        "max_penetration_by_pair": worst,
        "max_object_overlap_right_after_growth": worst_with_growth,
        f"max_agent_object_overlap_first_{SETTLE_STEPS}_steps_after_reset": worst_settling,
        "penetration_bound": PENETRATION_BOUND,
        "size_min": size_lo,
        "size_max": size_hi,
        "initial_size_min": float(initial_min),
        "held_fraction": held_steps / env_steps,
        "grasp_events": grasp_events,
        "growth_events": grow_events,
        "resets": resets,
        "held_bookkeeping_errors": bad_held,
        "config": asdict(cfg),
    }
    figures["ok"] = bool(
        nan_count == 0
        and penetration < PENETRATION_BOUND
        and max_abs <= cfg.arena_half_width
        and initial_min - 1e-12 <= size_lo
        and size_hi <= cfg.max_size + 1e-12
        and bad_held == 0
    )
    return figures
