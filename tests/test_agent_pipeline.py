"""The pieces composed as the training loop will call them: goals → replay → HER → DDPG → Polyak, seeded."""

import numpy as np
import torch

from imagine_phys.agent.ddpg import DDPGConfig, ddpg_update, make_learner, update_targets
from imagine_phys.agent.goals import GoalConfig, GoalMemory, GoalSampler
from imagine_phys.agent.her import EmbeddingTable, HERConfig, PredicateOracleScorer, relabel
from imagine_phys.agent.replay import EpisodeReplay, ReplayConfig

T = 50
GOALS = ["late", "early"]


def reached(states: np.ndarray, goal: str) -> np.ndarray:
    """'late': the clock feature (column 0, the body x) is past half the episode; 'early': before."""
    clock = states[:, 0]
    return clock > 0.5 if goal == "late" else clock < 0.5


def fill_replay(rng: np.random.Generator, n: int = 60) -> EpisodeReplay:
    obs = (0.1 * rng.standard_normal((n, T + 1, 240))).astype(np.float32)
    obs[:, :, 0] = np.linspace(0.0, 1.0, T + 1)[None, :]  # a clock every per-object sub-state sees
    replay = EpisodeReplay(ReplayConfig(capacity_episodes=n))
    replay.add_episodes(obs, rng.uniform(-1, 1, (n, T, 3)), [GOALS] * n)
    return replay


def train(seed: int, updates: int = 150) -> tuple[torch.nn.Module, EmbeddingTable, list[float]]:
    rng = np.random.default_rng(seed)
    memory, sampler = GoalMemory(), GoalSampler(GoalConfig(), seed=seed)
    assert sampler.sample(memory, 2, episode=0).goals == (None, None)
    memory.observe(GOALS, episode=1)
    replay = fill_replay(rng)
    embed = EmbeddingTable(GOALS, torch.randn(2, 100, generator=torch.Generator().manual_seed(seed)))
    config = DDPGConfig()
    learner = make_learner(config, seed=seed)
    scorer = PredicateOracleScorer(reached)
    losses = []
    for k in range(updates):
        sample = replay.sample(256, rng)
        batch, _ = relabel(
            sample, replay.goal_names, scorer=scorer, embed=embed, known=memory.known, rng=rng, config=HERConfig()
        )
        losses.append(ddpg_update(learner, batch, config).critic_loss.item())
        if (k + 1) % 25 == 0:
            update_targets(learner, config)
    return learner.critic, embed, losses


def test_critic_learns_which_states_reach_which_goal() -> None:
    critic, embed, losses = train(seed=0)
    assert np.isfinite(losses).all()
    obs = np.zeros((4, 240), dtype=np.float32)
    obs[:, 0] = [0.9, 0.9, 0.1, 0.1]  # late, late, early, early states
    goals = embed(["late", "early", "late", "early"])
    with torch.no_grad():
        q = critic(torch.from_numpy(obs), goals, torch.zeros(4, 3))
    assert q[0] > q[1] + 0.3  # from a late state, 'late' is reached and 'early' never will be again
    assert q[3] > q[2]  # from an early state, 'early' is reached now and 'late' only later


def test_training_is_deterministic_given_the_seed() -> None:
    _, _, a = train(seed=3, updates=20)
    _, _, b = train(seed=3, updates=20)
    assert a == b
