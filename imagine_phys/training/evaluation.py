"""Evaluation of a goal-conditioned policy (docs/evaluation.md, Success rates): greedy episodes per goal judged by the
social partner.

The policy is any callable ``policy(obs (B, 240) float32, goals: list[str]) -> actions (B, 3)``, so the learned
agent, a random policy or a baseline are evaluated by the same code. Episodes of all (goal, repeat) pairs are run
in parallel arenas of one native vector env.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from grammar.split import TYPE_NAMES, make_split
from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.registry import ENVS
from imagine_phys.scene.kinds import Kind

Policy = Callable[[np.ndarray, list[str]], np.ndarray]
#: The registered env id of each backend, from the env table (``"kinematic"`` → ``ImaginePhys/PlaygroundKinematic-v0``).
ENV_IDS: dict[str, str] = {entry.backend.value: entry.id for entry in ENVS}


@dataclass(frozen=True)
class EvalResult:
    """Success rates per goal and their aggregates; ``to_json`` gives the public ``imagine-phys eval`` keys."""

    sr_per_goal: dict[str, float]
    sr_train: float
    sr_test: float
    sr_by_type: dict[str, float]
    sr_by_predicate: dict[str, float]
    episodes_per_goal: int
    adaptation: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "sr_train": self.sr_train,
            "sr_test": self.sr_test,
            "sr_by_type": self.sr_by_type,
            "sr_by_predicate": self.sr_by_predicate,
            "episodes_per_goal": self.episodes_per_goal,
            "adaptation": self.adaptation,
            "sr_per_goal": self.sr_per_goal,
        }


def make_vector_env(backend: str, num_envs: int, physics: PhysicsConfig | None = None, **kwargs: Any) -> Any:
    """The native vector Playground of a backend (``physics`` only for the physics backend)."""
    if backend not in ENV_IDS:
        raise ValueError(f"unknown backend {backend!r}: choose {', '.join(ENV_IDS)}")
    extra: dict[str, Any] = {"physics": physics} if physics is not None else {}
    return gym.make_vec(ENV_IDS[backend], num_envs=num_envs, vectorization_mode="vector_entry_point", **extra,
                        **kwargs)


def run_episodes(
    policy: Policy,
    goals: Sequence[str],
    backend: str = "kinematic",
    *,
    seed: int = 0,
    physics: PhysicsConfig | None = None,
    max_arenas: int = 512,
    scenes: Sequence[Any] | None = None,
    track_contacts: bool = False,
) -> tuple[np.ndarray, list[dict[str, list[str]]], np.ndarray | None]:
    """One greedy episode per entry of ``goals``; returns (success (G,) bool, descriptions, contact history).

    The contact history (G, K, K) is, when asked, whether each pair of objects touched at any step.
    """
    success = np.zeros(len(goals), dtype=bool)
    descriptions: list[dict[str, list[str]]] = []
    touched: list[np.ndarray] = []
    n = min(max_arenas, max(1, len(goals)))
    env = make_vector_env(backend, n, physics, autoreset_goals="random")
    try:
        for start in range(0, len(goals), n):
            chunk = list(goals[start:start + n])
            m = len(chunk)
            mask = np.zeros(n, dtype=bool)
            mask[:m] = True
            options: dict[str, Any] = {"goals": chunk + [None] * (n - m)}
            if scenes is not None:
                options["scenes"] = list(scenes[start:start + n]) + [None] * (n - m)
            obs, _ = env.reset(seed=seed + start, options=options)
            padded = chunk + [chunk[0]] * (n - m)
            contact = np.zeros((n, 3, 3), dtype=bool)
            for _ in range(env.unwrapped.max_episode_steps):
                obs, _, _, truncated, info = env.step(policy(obs, padded))
                if track_contacts:
                    contact |= env.unwrapped.playground.backend.object_contacts()
                if truncated.any():
                    said = info["descriptions"]
                    for i in range(m):
                        descriptions.append(said[i])
                        success[start + i] = chunk[i] in said[i]["train"] or chunk[i] in said[i]["test"]
                    break
            touched.append(contact[:m])
    finally:
        env.close()
    return success, descriptions, (np.concatenate(touched) if track_contacts else None)


def evaluate(
    policy: Policy,
    backend: str = "kinematic",
    *,
    episodes_per_goal: int = 2,
    seed: int = 0,
    physics: PhysicsConfig | None = None,
    goals: Sequence[str] | None = None,
    max_arenas: int = 512,
) -> EvalResult:
    """SR on every train and test goal (or ``goals``), averaged per goal, per generalization type and predicate."""
    split = make_split()
    goal_list = list(goals) if goals is not None else list(split.train) + list(split.test)
    repeated = [g for g in goal_list for _ in range(episodes_per_goal)]
    success, _, _ = run_episodes(policy, repeated, backend, seed=seed, physics=physics, max_arenas=max_arenas)
    per_goal = success.reshape(len(goal_list), episodes_per_goal).mean(axis=1)
    sr = {g: float(v) for g, v in zip(goal_list, per_goal, strict=True)}
    train = [sr[g] for g in split.train if g in sr]
    test = [sr[g] for g in split.test if g in sr]
    by_type = {t: _mean([sr[g] for g in split.test_by_type[t] if g in sr]) for t in TYPE_NAMES}
    by_predicate = {p: _mean([sr[g] for g in split.train if g in sr and g.split()[0] == p])
                    for p in ("Go", "Grasp", "Grow")}
    return EvalResult(sr, _mean(train), _mean(test), by_type, by_predicate, episodes_per_goal)


def grow_plant_adaptation(
    policy: Policy,
    backend: str = "kinematic",
    *,
    episodes_per_goal: int = 5,
    seed: int = 0,
    physics: PhysicsConfig | None = None,
) -> dict[str, float]:
    """Behavioural adaptation (docs/evaluation.md, Behavioural adaptation): on Grow-plant test goals with both supplies
    present, how often the agent brought water vs food to the target (fraction of episodes where each touched slot 0).
    """
    split = make_split()
    goals = [g for g in split.test_by_type["type5"] for _ in range(episodes_per_goal)]
    scenes = _with_both_supplies(goals, backend, seed, physics)
    _, _, touched = run_episodes(policy, goals, backend, seed=seed, physics=physics, scenes=scenes,
                                 track_contacts=True)
    assert touched is not None
    water = touched[:, 0, 1].mean() if len(goals) else float("nan")
    food = touched[:, 0, 2].mean() if len(goals) else float("nan")
    return {"water": float(water), "food": float(food), "episodes": float(len(goals))}


def _with_both_supplies(
    goals: Sequence[str], backend: str, seed: int, physics: PhysicsConfig | None
) -> list[list[dict[str, Any]]]:
    """Scenes organised for each goal (target in slot 0, water in slot 1) with food forced into slot 2."""
    from imagine_phys.scene.model import scene_to_dicts

    env = make_vector_env(backend, len(goals), physics)
    try:
        env.reset(seed=seed, options={"goals": list(goals)})
        pg = env.unwrapped.playground
        scenes = [scene_to_dicts(pg.scene, i) for i in range(len(goals))]
        for scene, kinds in zip(scenes, pg.scene.kind, strict=True):
            if kinds[1] != Kind.WATER:  # the organiser always puts water beside a plant target
                raise RuntimeError("expected water in slot 1 of a Grow-plant scene")
            scene[2]["type"] = "food"
    finally:
        env.close()
    return scenes


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else float("nan")
