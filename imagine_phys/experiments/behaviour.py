"""Behavioural statistics of a policy on a backend, read from the backend's state at every step.

Per episode (one greedy episode per entry of ``goals``):

- **pushes**: steps where an object that is not held (before and after the step) moved by more than
  ``PUSH_EPS`` — impossible on the kinematic backend (the agent passes through objects), the physics backend's
  signature;
- **blocked moves**: steps whose commanded displacement (``0.15 · a[0:2]``, clipped to the arena) is longer than
  ``MIN_MOVE`` but the agent covered less than half of it — objects stopping the agent (a held one pressed against a
  wall included), not the agent's own contact with the walls;
- **time to grasp**: the first step at which something is held (episodes that grasp), and the grasp rate;
- **steps to grow**: the first step at which an object grows (episodes in which one does), and the grow rate;
- **success**: the goal is in the social partner's description of the final state.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from imagine_phys.scene.arena import AGENT_SIZE, ARENA_HALF_WIDTH, MOVE_SCALE

Policy = Callable[[np.ndarray, list[str]], np.ndarray]
PUSH_EPS = 1e-3
MIN_MOVE = 0.02
PREDICATES = ("Go", "Grasp", "Grow")


@dataclass(frozen=True)
class EpisodeTrace:
    """Per-episode counters (arrays of shape (E,))."""

    goals: tuple[str, ...]
    success: np.ndarray
    push_steps: np.ndarray
    pushed_distance: np.ndarray
    blocked_steps: np.ndarray
    moving_steps: np.ndarray
    first_grasp: np.ndarray
    """Step index (1-based) of the first grasp; -1 when the episode never grasps."""
    first_grow: np.ndarray
    """Step index (1-based) of the first step an object grew in; -1 when none did."""


@dataclass(frozen=True)
class BehaviourStats:
    """Means over episodes (``by_predicate``: the same restricted to goals of each predicate)."""

    episodes: int
    success: float
    push_rate: float
    """Fraction of episodes with at least one push."""
    pushes_per_episode: float
    pushed_distance: float
    """Mean total distance non-held objects moved per episode."""
    blocked_fraction: float
    """Blocked moves / moves longer than ``MIN_MOVE``."""
    grasp_rate: float
    time_to_grasp: float
    """Mean first-grasp step over the episodes that grasp (NaN if none)."""
    grow_rate: float
    """Fraction of episodes in which an object grows."""
    steps_to_grow: float
    """Mean step of the first growth over the episodes with one (NaN if none)."""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def trace_episodes(
    policy: Policy, goals: Sequence[str], backend: str, *, seed: int = 0, max_arenas: int = 256
) -> EpisodeTrace:
    """Run one greedy episode per goal (arenas organised for it) and count the events of the module docstring."""
    from imagine_phys.training.evaluation import make_vector_env

    parts: list[dict[str, np.ndarray]] = []
    n = min(max_arenas, max(1, len(goals)))
    env = make_vector_env(backend, n, autoreset_goals="random")
    try:
        for start in range(0, len(goals), n):
            chunk = list(goals[start:start + n])
            padded = chunk + [chunk[0]] * (n - len(chunk))
            parts.append({k: v[: len(chunk)] for k, v in _run_chunk(env, policy, padded, seed + start).items()})
    finally:
        env.close()
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]} if parts else {}
    return EpisodeTrace(tuple(goals), **cat) if cat else EpisodeTrace(tuple(goals), *(np.zeros(0),) * 7)


def _run_chunk(env: Any, policy: Policy, goals: list[str], seed: int) -> dict[str, np.ndarray]:
    n = len(goals)
    obs, _ = env.reset(seed=seed, options={"goals": goals})
    b = env.unwrapped.playground.backend
    limit = ARENA_HALF_WIDTH - AGENT_SIZE / 2
    push_steps = np.zeros(n, dtype=np.int64)
    pushed = np.zeros(n)
    blocked = np.zeros(n, dtype=np.int64)
    moving = np.zeros(n, dtype=np.int64)
    first_grasp = np.full(n, -1, dtype=np.int64)
    first_grow = np.full(n, -1, dtype=np.int64)
    success = np.zeros(n, dtype=bool)
    slots = np.arange(b.num_objects)
    for t in range(env.unwrapped.max_episode_steps):
        agent0, obj0, held0, size0 = b.agent_pos.copy(), b.obj_pos.copy(), b.held.copy(), b.obj_size.copy()
        action = np.asarray(policy(obs, goals), dtype=np.float64)
        obs, _, _, truncated, info = env.step(action)
        if truncated.any():  # the autoreset already replaced the state: judge from the descriptions only
            said = info["descriptions"]
            success = np.array([g in said[i]["train"] or g in said[i]["test"] for i, g in enumerate(goals)])
            break
        # the move asked for, both ends clipped to where the agent's centre can be on either backend (the kinematic
        # centre reaches ±1.2, the physics disc stops at ±(1.2 − radius)): walls never count as blocking
        start = np.clip(agent0, -limit, limit)
        target = np.clip(agent0 + MOVE_SCALE * np.clip(action[:, :2], -1, 1), -limit, limit)
        commanded = np.linalg.norm(target - start, axis=1)
        actual = np.linalg.norm(b.agent_pos - agent0, axis=1)
        is_move = commanded > MIN_MOVE
        moving += is_move
        blocked += is_move & (actual < 0.5 * commanded)
        free = (slots[None, :] != held0[:, None]) & (slots[None, :] != b.held[:, None])
        moved = np.linalg.norm(b.obj_pos - obj0, axis=2) * free
        push_steps += (moved > PUSH_EPS).any(axis=1)
        pushed += np.where(moved > PUSH_EPS, moved, 0.0).sum(axis=1)
        first_grasp = np.where((first_grasp < 0) & (b.held >= 0), t + 1, first_grasp)
        grew = (b.obj_size > size0).any(axis=1)
        first_grow = np.where((first_grow < 0) & grew, t + 1, first_grow)
    return {"success": success, "push_steps": push_steps, "pushed_distance": pushed, "blocked_steps": blocked,
            "moving_steps": moving, "first_grasp": first_grasp, "first_grow": first_grow}


def summarize_trace(trace: EpisodeTrace, mask: np.ndarray | None = None) -> BehaviourStats:
    """Means over the episodes selected by ``mask`` (all by default)."""
    m = np.ones(len(trace.goals), dtype=bool) if mask is None else mask
    e = int(m.sum())
    if e == 0:
        nan = float("nan")
        return BehaviourStats(0, nan, nan, nan, nan, nan, nan, nan, nan, nan)
    grasped = trace.first_grasp[m] >= 0
    grown = trace.first_grow[m] >= 0
    moves = trace.moving_steps[m].sum()
    return BehaviourStats(
        episodes=e,
        success=float(trace.success[m].mean()),
        push_rate=float((trace.push_steps[m] > 0).mean()),
        pushes_per_episode=float(trace.push_steps[m].mean()),
        pushed_distance=float(trace.pushed_distance[m].mean()),
        blocked_fraction=float(trace.blocked_steps[m].sum() / moves) if moves else float("nan"),
        grasp_rate=float(grasped.mean()),
        time_to_grasp=float(trace.first_grasp[m][grasped].mean()) if grasped.any() else float("nan"),
        grow_rate=float(grown.mean()),
        steps_to_grow=float(trace.first_grow[m][grown].mean()) if grown.any() else float("nan"),
    )


def behaviour(
    policy: Policy, goals: Sequence[str], backend: str, *, seed: int = 0
) -> dict[str, dict[str, Any]]:
    """``{"all": stats, "Go": ..., "Grasp": ..., "Grow": ...}`` as JSON-friendly dicts."""
    trace = trace_episodes(policy, goals, backend, seed=seed)
    predicate = np.array([g.split()[0] for g in goals])
    out = {"all": summarize_trace(trace).to_json()}
    out.update({p: summarize_trace(trace, predicate == p).to_json() for p in PREDICATES})
    return out
