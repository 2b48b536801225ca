"""The observation oracle judges goals exactly as the social partner describes final states."""

from __future__ import annotations

import numpy as np

from grammar.goals import achievable_goals
from grammar.split import make_split
from imagine_phys.envs.obs_oracle import ObservationOracle
from imagine_phys.expert import ScriptedExpert
from imagine_phys.training.evaluation import make_vector_env


def _expert_final_states(goals: list[str], noise: float) -> tuple[np.ndarray, np.ndarray]:
    env = make_vector_env("kinematic", len(goals), autoreset_goals="random")
    env.reset(seed=3, options={"goals": goals})
    expert, rng = ScriptedExpert(noise=noise), np.random.default_rng(0)
    info: dict = {}
    for _ in range(50):
        _, _, _, _, info = env.step(expert.act(env.unwrapped.playground, rng))
    env.close()
    return info["final_obs"], info["descriptions"]


def test_oracle_agrees_with_the_social_partner_on_every_goal() -> None:
    goals = [str(g) for g in achievable_goals()]
    split = make_split()
    every_goal = [*split.train, *split.test]
    for noise in (0.0, 0.5):
        final, descriptions = _expert_final_states(goals, noise)
        table = ObservationOracle().all_pairs(final, every_goal)
        for row, said in zip(table, descriptions, strict=True):
            assert {g for g, v in zip(every_goal, row, strict=True) if v} == set(said["train"]) | set(said["test"])


def test_unparseable_goals_are_never_satisfied_and_paired_matches_all_pairs() -> None:
    goals = ["Go top", "Grasp red blue thing", "Grasp any animal"]
    final, _ = _expert_final_states(["Grasp any animal"] * 8, 0.0)
    oracle = ObservationOracle()
    table = oracle.all_pairs(final, goals)
    assert not table[:, 1].any() and table[:, 2].all()
    assert np.array_equal(oracle.paired(final, ["Grasp any animal"] * 8), table[:, 2])
