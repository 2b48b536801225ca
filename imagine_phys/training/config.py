"""Training configuration: one flat frozen dataclass per concern, and the ``paper`` / ``quick`` presets.

Mapping from the original's 6 MPI workers to our single vectorised process (documented in the README):
the original collects 2 episodes per worker per cycle (12 episodes in all) and each worker then runs 50 updates of
batch 256 whose gradients are summed over workers. Summed gradients of 6 mean losses are one update on a batch of
6 × 256 = 1,536 transitions (Adam is insensitive to the factor 6). We therefore collect ``episodes_per_cycle = 12``
episodes in parallel arenas with batched actor calls and run ``updates_per_cycle = 50`` updates of batch 1,536:
the same 6,400 sampled transitions per collected episode (the update-to-data ratio), 2,500 updates per 600-episode
epoch instead of 6 × 2,500 = 15,000 batch-256 updates.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

Backend = Literal["kinematic", "physics"]
Architecture = Literal["ma", "fa"]
RewardKind = Literal["learned", "oracle"]
Imagination = Literal["none", "cgh", "low_coverage", "low_precision", "oracle", "random"]


@dataclass(frozen=True)
class EnvConfig:
    """Which Playground the agent lives in and how many arenas are stepped together."""

    backend: Backend = "kinematic"
    """Dynamics backend: the original kinematic Playground or the pymunk physics one."""
    episodes_per_cycle: int = 12
    """Arenas stepped in parallel; one cycle collects one episode in each (6 workers × 2 in the original)."""


@dataclass(frozen=True)
class PolicyConfig:
    """Actor-critic and DDPG hyper-parameters (SPEC §4)."""

    architecture: Architecture = "ma"
    gamma: float = 0.98
    lr_actor: float = 1e-3
    lr_critic: float = 1e-3
    polyak: float = 0.95
    action_l2: float = 1.0
    noise_eps: float = 0.2
    """Std of the Gaussian noise added to actions while exploring."""
    random_eps: float = 0.3
    """Probability of a uniform random action while exploring."""
    greedy_cycle_fraction: float = 0.1
    """Fraction of cycles acting greedily (no exploration noise)."""
    batch_size: int = 1536
    """Transitions per update (6 workers × 256 in the original, gradients summed)."""
    updates_per_cycle: int = 50
    bf16: bool = False
    """Run network forward passes under bfloat16 autocast (CPU AMX); float32 when False."""


@dataclass(frozen=True)
class ReplayConfig:
    """Episode replay and hindsight relabelling with the learned reward."""

    capacity_transitions: int = 1_000_000
    her_candidates: int = 50
    her_positive_ratio: float = 0.5
    reward_on_next_state: bool = True
    """Judge relabelled rewards on s_{t+1} (the state the action reached); the original judged s_t."""


@dataclass(frozen=True)
class RewardConfig:
    """The learned reward function (SPEC §3) or the oracle (social-partner descriptions) for ablations."""

    kind: RewardKind = "learned"
    architecture: Literal["mar", "far"] = "mar"
    update_every_episodes: int = 1200
    memory_size: int = 50_000
    batch_size: int = 512
    max_epochs: int = 100
    batches_per_epoch: int = 200
    patience: int = 15
    positive_ratio: float = 0.2


@dataclass(frozen=True)
class ImaginationConfig:
    """Goal imagination: which heuristic and when it starts."""

    method: Imagination = "cgh"
    onset_epoch: int = 10
    """First epoch (0-based) at which the agent imagines goals; ignored when method is 'none'."""
    imagined_goal_probability: float = 0.5
    """Probability of targeting an imagined goal once imagination is on."""


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation done at the end of epochs."""

    every_epochs: int = 1
    episodes_per_goal: int = 2
    """Greedy episodes per train/test goal at each evaluation (more in `imagine-phys eval`)."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs; stored as config.json in the run directory."""

    seed: int = 0
    epochs: int = 167
    episodes_per_epoch: int = 600
    device: str = "cpu"
    checkpoint_every_epochs: int = 1
    env: EnvConfig = field(default_factory=EnvConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    imagination: ImaginationConfig = field(default_factory=ImaginationConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)

    @property
    def cycles_per_epoch(self) -> int:
        return max(1, self.episodes_per_epoch // self.env.episodes_per_cycle)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        sections = {f.name: f.type for f in dataclasses.fields(cls)}
        nested = {"env": EnvConfig, "policy": PolicyConfig, "replay": ReplayConfig, "reward": RewardConfig,
                  "imagination": ImaginationConfig, "eval": EvalConfig}
        kwargs = {k: (nested[k](**v) if k in nested else v) for k, v in data.items() if k in sections}
        return cls(**kwargs)


#: The original's hyper-parameters: 167 epochs of 600 episodes, learned MAR reward, CGH from epoch 10, MA policy.
PAPER = TrainConfig()

#: A small budget that learns visibly in minutes on a laptop-class CPU.
QUICK = TrainConfig(
    epochs=20,
    episodes_per_epoch=240,
    policy=PolicyConfig(batch_size=256, updates_per_cycle=40),
    reward=RewardConfig(update_every_episodes=240, max_epochs=30, batches_per_epoch=50, patience=5),
    imagination=ImaginationConfig(onset_epoch=5),
)

PRESETS: dict[str, TrainConfig] = {"paper": PAPER, "quick": QUICK}
