"""Glue between the training loop and :class:`~imagine_phys.viz.training.TrainingRecorder` (``train --record``).

:func:`epoch_callback` returns an ``on_epoch(trainer, row)`` for ``imagine_phys.training.runner.train``. It uses
only these members of the trainer: ``epoch``, ``episodes``, ``embed(goals)``, ``policy(obs, goals)``,
``reward_model.explain(states, emb)``, ``learner.actor.attention(emb)``, ``goals.known`` / ``goals.imagined`` and
``config.loop.backend``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from imagine_phys.viz.training import TrainingRecorder

#: Goals whose attention vectors are drawn by default: one per predicate, test goals of types 3–5 included.
ATTENTION_GOALS = ("Go top left", "Grasp red cat", "Grasp any animal", "Grasp any fly", "Grow green tree")
#: Goals of the sampled (greedy) episodes recorded every K epochs.
EPISODE_GOALS = ("Grasp any animal", "Grow any plant")
#: The map needs a few points to mean anything.
MIN_EMBEDDED_GOALS = 5
ENV_IDS = {"kinematic": "ImaginePhys/PlaygroundKinematic-v0", "physics": "ImaginePhys/PlaygroundPhysics-v0"}


def attention_vectors(trainer: Any, goals: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """(α_g of the reward, β_g of the policy) for ``goals``: arrays (G, D_α), (G, D_β)."""
    import torch

    with torch.no_grad():
        emb = trainer.embed(list(goals))
        states = torch.zeros(len(goals), 240, device=emb.device)
        alpha = trainer.reward_model.explain(states, emb).attention
        beta = trainer.learner.actor.attention(emb)
    return alpha.float().cpu().numpy(), beta.float().cpu().numpy()


def greedy_episode(trainer: Any, goal: str, env_id: str, seed: int) -> tuple[Any, np.ndarray, np.ndarray, Any]:
    """One greedy episode of the trainer's policy: (meta, observations (R, 240), rewards (T,), descriptions)."""
    import gymnasium as gym

    import imagine_phys  # noqa: F401  (registers the envs)
    from imagine_phys.envs.playground import PlaygroundEnv
    from imagine_phys.viz.sources import meta_from_playground

    env = gym.make(env_id)
    try:
        obs, _ = env.reset(seed=seed, options={"goal": goal})
        base = env.unwrapped
        if not isinstance(base, PlaygroundEnv):
            raise TypeError(f"{env_id} is not a Playground env: {type(base).__name__}")
        meta = meta_from_playground(base.playground, goal=goal)
        observations, rewards, done = [obs], [], False
        info: dict[str, Any] = {}
        while not done:
            action = np.asarray(trainer.policy(obs[None], [goal]))[0]
            obs, reward, terminated, truncated, info = env.step(action)
            observations.append(obs)
            rewards.append(reward)
            done = terminated or truncated
    finally:
        env.close()
    return meta, np.stack(observations), np.asarray(rewards), info.get("descriptions")


def epoch_callback(
    recorder: TrainingRecorder,
    *,
    attention_goals: Sequence[str] = ATTENTION_GOALS,
    episode_goals: Sequence[str] = EPISODE_GOALS,
    env_id: str | None = None,
) -> Callable[[Any, Mapping[str, Any]], None]:
    """``on_epoch(trainer, row)``: the row's scalars every epoch; on epochs ``recorder.should_record`` accepts, the
    attention vectors of ``attention_goals``, a t-SNE of the known and imagined goals' embeddings, and one greedy
    episode per ``episode_goals`` (on ``env_id``, default the trainer's backend)."""

    def on_epoch(trainer: Any, row: Mapping[str, Any]) -> None:
        epoch = int(row.get("epoch", trainer.epoch))
        recorder.log_epoch(epoch, row, episodes=int(row.get("episodes", trainer.episodes)))
        if not recorder.should_record(epoch):
            return
        if attention_goals:
            alpha, beta = attention_vectors(trainer, attention_goals)
            for goal, a, b in zip(attention_goals, alpha, beta, strict=True):
                recorder.log_attention(epoch, goal, a, kind="alpha")
                recorder.log_attention(epoch, goal, b, kind="beta")
        goals = list(dict.fromkeys([*trainer.goals.known, *trainer.goals.imagined]))
        if len(goals) >= MIN_EMBEDDED_GOALS:
            recorder.log_embeddings(epoch, goals, trainer.embed(goals).float().cpu().numpy(), seed=epoch)
        env = env_id or ENV_IDS[trainer.config.loop.backend]
        for i, goal in enumerate(episode_goals):
            meta, observations, rewards, descriptions = greedy_episode(trainer, goal, env, seed=1000 * epoch + i)
            recorder.log_episode(epoch, meta, observations, rewards=rewards, descriptions=descriptions)

    return on_epoch
