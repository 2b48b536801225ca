"""DDPG for goal-conditioned policies (docs/agent.md, DDPG): one update as a function, Polyak averaging as another.

``ddpg_update(learner, batch, config)`` takes a relabelled :class:`Batch` and returns :class:`UpdateInfo` (named
losses and diagnostics, detached 0-d tensors). As in the HER-DDPG baseline the original builds on, the critic and
the actor gradients are both taken at the *current* parameters and applied together (the actor's gradient does not
see this step's critic update); the actor loss back-propagates through the critic without computing critic weight
gradients. ``polyak_update`` moves the target networks once per cycle.
"""

from __future__ import annotations

import copy
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from imagine_phys.agent.networks import ACTION_DIM, GOAL_DIM, Architecture, make_actor, make_critic


class Batch(NamedTuple):
    """A relabelled batch of transitions, all float32 tensors."""

    obs: torch.Tensor
    """(B, 240) s_t."""
    goal_emb: torch.Tensor
    """(B, 100) goal embeddings (constants: no gradient flows into the encoder)."""
    action: torch.Tensor
    """(B, 3) a_t."""
    reward: torch.Tensor
    """(B,) 0 (goal reached) or −1."""
    next_obs: torch.Tensor
    """(B, 240) s_{t+1}."""


class UpdateInfo(NamedTuple):
    """Named loss terms and diagnostics of one update (detached 0-d tensors)."""

    critic_loss: torch.Tensor
    """MSE between Q(s, a, g) and the clamped target."""
    actor_loss: torch.Tensor
    """−mean Q(s, π(s, g), g) + action_l2 · mean π²."""
    actor_q: torch.Tensor
    """mean Q(s, π(s, g), g)."""
    action_l2: torch.Tensor
    """mean π² (before its coefficient)."""
    q_mean: torch.Tensor
    """mean Q(s, a, g) on the batch actions."""
    target_mean: torch.Tensor
    """mean clamped target y."""
    target_clamped: torch.Tensor
    """fraction of targets that hit the [target_min, target_max] clamp."""
    reward_mean: torch.Tensor
    """mean reward of the batch (−1 + fraction of positives)."""


@dataclass(frozen=True)
class DDPGConfig:
    """HER-DDPG hyper-parameters (docs/agent.md, DDPG; the original's values)."""

    architecture: Architecture = Architecture.MODULAR
    """``ma`` (modular attention) or ``fa`` (flat attention) actor and critic."""
    gamma: float = 0.98
    """Discount factor."""
    target_min: float = -50.0
    """Lower clamp of the critic target, −1/(1−γ) for rewards in {−1, 0}."""
    target_max: float = 0.0
    """Upper clamp of the critic target."""
    action_l2: float = 1.0
    """Coefficient of the actor's mean(π²) penalty."""
    actor_lr: float = 1e-3
    """Adam learning rate of the actor."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic."""
    polyak: float = 0.95
    """Target ← polyak · target + (1 − polyak) · online, once per cycle."""
    bf16: bool = False
    """Run the forward passes under bfloat16 autocast (CPU AMX); losses and optimiser state stay float32."""
    goal_dim: int = GOAL_DIM
    """Size of goal embeddings."""


@dataclass
class Learner:
    """Online and target actor/critic with their optimisers: everything an update mutates."""

    actor: nn.Module
    critic: nn.Module
    actor_target: nn.Module
    critic_target: nn.Module
    actor_optim: torch.optim.Optimizer
    critic_optim: torch.optim.Optimizer

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume training bit-exactly."""
        return {name: getattr(self, name).state_dict() for name in _LEARNER_PARTS}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        for name in _LEARNER_PARTS:
            getattr(self, name).load_state_dict(state[name])


_LEARNER_PARTS = ("actor", "critic", "actor_target", "critic_target", "actor_optim", "critic_optim")


def make_learner(config: DDPGConfig = DDPGConfig(), seed: int = 0) -> Learner:
    """Fresh networks (He init from ``seed``, leaving the global torch RNG untouched), targets and Adam optimisers."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        actor = make_actor(config.architecture, config.goal_dim)
        critic = make_critic(config.architecture, config.goal_dim)
    actor_target, critic_target = copy.deepcopy(actor), copy.deepcopy(critic)
    for target in (actor_target, critic_target):
        target.requires_grad_(False)
    return Learner(
        actor, critic, actor_target, critic_target, _adam(actor, config.actor_lr), _adam(critic, config.critic_lr)
    )


def _adam(module: nn.Module, lr: float) -> torch.optim.Optimizer:
    """Adam with the fused kernel where this torch build has it (2× faster on CPU than the per-tensor loop)."""
    try:
        return torch.optim.Adam(module.parameters(), lr=lr, fused=True)
    except (RuntimeError, TypeError):  # older torch: no fused CPU Adam
        return torch.optim.Adam(module.parameters(), lr=lr, foreach=True)


def _autocast(enabled: bool) -> Any:
    return torch.autocast("cpu", dtype=torch.bfloat16) if enabled else nullcontext()


def bootstrap_target(learner: Learner, batch: Batch, config: DDPGConfig) -> torch.Tensor:
    """Unclamped r + γ Q'(s', π'(s', g), g), (B,) float32, no gradient."""
    with torch.no_grad(), _autocast(config.bf16):
        next_action = learner.actor_target(batch.next_obs, batch.goal_emb)
        next_q = learner.critic_target(batch.next_obs, batch.goal_emb, next_action).float()
    return batch.reward + config.gamma * next_q


def critic_target(learner: Learner, batch: Batch, config: DDPGConfig) -> torch.Tensor:
    """y = clamp(r + γ Q'(s', π'(s', g), g), target_min, target_max), (B,) float32, no gradient."""
    return bootstrap_target(learner, batch, config).clamp_(config.target_min, config.target_max)


def ddpg_update(learner: Learner, batch: Batch, config: DDPGConfig = DDPGConfig()) -> UpdateInfo:
    """One critic and one actor Adam step on ``batch``; returns the loss terms and diagnostics."""
    raw_target = bootstrap_target(learner, batch, config)
    target = raw_target.clamp(config.target_min, config.target_max)
    critic_params = list(learner.critic.parameters())
    with _autocast(config.bf16):
        q = learner.critic(batch.obs, batch.goal_emb, batch.action).float()
        pi = learner.actor(batch.obs, batch.goal_emb)
        pi_q = learner.critic(batch.obs, batch.goal_emb, pi).float()
    pi = pi.float()
    critic_loss = torch.mean((q - target) ** 2)
    action_l2 = torch.mean(pi**2)
    actor_loss = -pi_q.mean() + config.action_l2 * action_l2

    learner.critic_optim.zero_grad(set_to_none=True)
    learner.actor_optim.zero_grad(set_to_none=True)
    critic_loss.backward(inputs=critic_params)
    actor_loss.backward(inputs=list(learner.actor.parameters()))
    learner.critic_optim.step()
    learner.actor_optim.step()

    clamped = (raw_target < config.target_min) | (raw_target > config.target_max)
    return UpdateInfo(
        critic_loss=critic_loss.detach(),
        actor_loss=actor_loss.detach(),
        actor_q=pi_q.detach().mean(),
        action_l2=action_l2.detach(),
        q_mean=q.detach().mean(),
        target_mean=target.mean(),
        target_clamped=clamped.float().mean(),
        reward_mean=batch.reward.mean(),
    )


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, polyak: float) -> None:
    """target ← polyak · target + (1 − polyak) · source, parameter-wise (buffers copied)."""
    if not 0.0 <= polyak <= 1.0:
        raise ValueError(f"polyak must be in [0, 1], got {polyak}")
    for param, other in zip(target.parameters(), source.parameters(), strict=True):
        param.lerp_(other, 1.0 - polyak)
    for buffer, value in zip(target.buffers(), source.buffers(), strict=True):
        buffer.copy_(value)


def update_targets(learner: Learner, config: DDPGConfig = DDPGConfig()) -> None:
    """Polyak-average both target networks (call once per cycle)."""
    polyak_update(learner.actor_target, learner.actor, config.polyak)
    polyak_update(learner.critic_target, learner.critic, config.polyak)


def explore(
    actions: np.ndarray, rng: np.random.Generator, noise_std: float = 0.2, random_prob: float = 0.3
) -> np.ndarray:
    """Exploration (docs/agent.md, Exploration) on (N, 3) greedy actions: add N(0, noise_std²), clip, and with
    ``random_prob`` replace the whole action by a uniform one."""
    noisy = np.clip(actions + noise_std * rng.standard_normal(actions.shape), -1.0, 1.0)
    uniform = rng.uniform(-1.0, 1.0, size=actions.shape)
    replace = rng.random(len(actions)) < random_prob
    return np.where(replace[:, None], uniform, noisy).astype(np.float32)


@torch.no_grad()
def act(actor: nn.Module, obs: np.ndarray, goal_emb: torch.Tensor, bf16: bool = False) -> np.ndarray:
    """Greedy (N, 3) float32 actions for (N, 240) numpy states: one batched actor call per env step."""
    with _autocast(bf16):
        out = actor(torch.as_tensor(obs, dtype=torch.float32), goal_emb)
    return out.float().numpy()


__all__ = [
    "ACTION_DIM",
    "Batch",
    "DDPGConfig",
    "Learner",
    "UpdateInfo",
    "act",
    "bootstrap_target",
    "critic_target",
    "ddpg_update",
    "explore",
    "make_learner",
    "polyak_update",
    "update_targets",
]
