"""Training configuration: the schedule of Algorithm 1 plus the per-concern configs of the parts it drives.

Mapping from the original's 6 MPI workers to our single vectorised process: the original collects 2 episodes per
worker per cycle (12 in all) and each worker then runs 50 updates of batch 256 whose gradients are summed over the
workers. Summed gradients of 6 mean losses are one update on 6 × 256 = 1,536 transitions (Adam is invariant to the
factor 6), with one hindsight candidate draw per 256 rows as in each worker. So the ``paper`` preset collects
``episodes_per_cycle = 12`` episodes in parallel arenas (batched actor calls) and runs ``updates_per_cycle = 50``
updates of ``batch_size = 1536`` (HER groups of 256): the same 6,400 sampled transitions per collected episode and
the same number of parameter updates per episode (2,500 per 600-episode epoch).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, replace
from typing import Any

from imagine_phys.agent.ddpg import DDPGConfig
from imagine_phys.agent.her import HERConfig, RewardOn
from imagine_phys.agent.networks import Architecture
from imagine_phys.agent.replay import ReplayConfig
from imagine_phys.reward.models import RewardArchitecture, RewardModelConfig
from imagine_phys.reward.trainer import RewardTrainConfig
from imagine_phys.training.loop_config import IMAGINATION_METHODS, NO_IMAGINATION, BackendName, LoopConfig, RewardKind

__all__ = [
    "IMAGINATION_METHODS",
    "NO_IMAGINATION",
    "PAPER",
    "PRESETS",
    "QUICK",
    "STUDY",
    "BackendName",
    "LoopConfig",
    "RewardKind",
    "TrainConfig",
    "go_sanity_config",
]


@dataclass(frozen=True)
class TrainConfig:
    """Everything a run needs; stored as config.json in its run directory."""

    loop: LoopConfig = field(default_factory=LoopConfig)
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    her: HERConfig = field(default_factory=HERConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    reward_model: RewardModelConfig = field(default_factory=RewardModelConfig)
    reward_train: RewardTrainConfig = field(default_factory=RewardTrainConfig)

    def to_dict(self) -> dict[str, Any]:
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict` (unknown keys are an error: they would be silently ignored otherwise)."""
        # every field is a section with a default factory (``callable`` also narrows away dataclasses' MISSING)
        parts = {f.name: f.default_factory for f in dataclasses.fields(cls) if callable(f.default_factory)}
        unknown = set(data) - set(parts)
        if unknown:
            raise ValueError(f"unknown config sections {sorted(unknown)}: sections are {', '.join(parts)}")
        stored = {name: {**_BEFORE_FIELD.get(name, {}), **data.get(name, {})} for name in parts}
        built = {name: type(parts[name]())(**stored[name]) for name in parts}
        loop = built["loop"]
        built["loop"] = replace(loop, backend=BackendName(loop.backend), eval_predicates=tuple(loop.eval_predicates),
                                predicates=tuple(loop.predicates))
        ddpg = built["ddpg"]
        built["ddpg"] = replace(ddpg, architecture=Architecture(ddpg.architecture))
        built["her"] = replace(built["her"], reward_on=RewardOn(built["her"].reward_on))
        reward_model = built["reward_model"]
        built["reward_model"] = replace(reward_model, architecture=RewardArchitecture(reward_model.architecture))
        return cls(**built)

    def with_overrides(self, **loop_overrides: Any) -> TrainConfig:
        """A copy with some loop fields changed; ``architecture`` sets the policy's (ma/fa)."""
        architecture = loop_overrides.pop("architecture", None)
        config = replace(self, loop=replace(self.loop, **loop_overrides))
        if architecture is not None:
            config = replace(config, ddpg=replace(config.ddpg, architecture=Architecture(architecture)))
        return config


#: Fields added after runs were stored, with the behaviour those runs had (a resumed old run keeps its schedule).
_BEFORE_FIELD: dict[str, dict[str, Any]] = {
    "loop": {"first_reward_update": None, "policy_updates_wait_for_reward": False, "imagined_goals_per_episode": 0,
             "reindex_on_imagination": True},
    "her": {"relabel_every_row": False, "cache_judgements": False},
    "reward_train": {"keep_optimizer": False},
    "reward_model": {"or_net": "sharp"},
}


def _plain(value: Any) -> Any:
    """JSON-friendly values (enums as their string values)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "value") and isinstance(value.value, str):
        return value.value
    return value


#: The original's hyper-parameters (docs/training.md, Presets): 167 epochs of 600 episodes, learned MAR reward
#: first trained at 600 episodes and then every 1,200 with one Adam throughout, no policy update before that, CGH from
#: epoch 10, every HER row relabelled, new episodes tested against 50 imagined goals, 6 × 20k episodes of replay (no
#: eviction within the run), modular-attention policy, 50 updates of 6 × 256 per 12 episodes, fp32.
PAPER = TrainConfig(
    her=HERConfig(relabel_every_row=True),
    replay=ReplayConfig(capacity_episodes=120_000),
    reward_train=RewardTrainConfig(keep_optimizer=True),
)

#: A small budget that learns visibly in minutes: batches of 256 (one worker's), reward updates every 240 episodes
#: with shorter patience, imagination from epoch 4. It keeps the project's first schedule (policy updates from the
#: first cycle, half of the HER rows relabelled, new episodes tested against every imagined goal and the replay
#: re-indexed at each imagination, a fresh Adam per reward update), on which the suite's learning test and its
#: measured margin (docs/results/learning_margin.json) were made, with the sharp OR net those were made on; results
#: are made with ``study`` or ``paper``.
QUICK = TrainConfig(
    loop=LoopConfig(
        epochs=25, episodes_per_epoch=240, episodes_per_cycle=12, updates_per_cycle=50, batch_size=256,
        reward_update_every=240, first_reward_update=None, policy_updates_wait_for_reward=False,
        imagination_from_epoch=4, imagined_goals_per_episode=0, reindex_on_imagination=True,
    ),
    reward_train=RewardTrainConfig(max_epochs=40, batches_per_epoch=50, patience=5),
    reward_model=RewardModelConfig(or_net="sharp"),
)

#: The imagination study's budget (docs/training.md, Presets): the original's co-training schedule (as ``paper``) on
#: 40 epochs of 600 episodes (24k episodes) with one worker's batch of 256, imagination from epoch 3 (1,800
#: episodes, once most train goals are known), quick's shorter reward updates, and a replay that holds the whole run.
#: It keeps the sharp OR net its seeds started on (the kinematic study is consistent across seeds; the soft OR's
#: effect on the reward is measured in docs/results/physics_reward.md).
STUDY = TrainConfig(
    loop=LoopConfig(
        epochs=40, episodes_per_epoch=600, episodes_per_cycle=12, updates_per_cycle=50, batch_size=256,
        reward_update_every=1200, first_reward_update=600, imagination_from_epoch=3,
    ),
    her=HERConfig(relabel_every_row=True),
    replay=ReplayConfig(capacity_episodes=24_000),
    reward_train=RewardTrainConfig(max_epochs=40, batches_per_epoch=50, patience=5, keep_optimizer=True),
    reward_model=RewardModelConfig(or_net="sharp"),
)

PRESETS: dict[str, TrainConfig] = {"paper": PAPER, "quick": QUICK, "study": STUDY}


def go_sanity_config(seed: int = 0, epochs: int = 4, episodes_per_epoch: int = 120) -> TrainConfig:
    """The smallest run that must learn: ``quick`` on Go goals only, with the oracle reward and no imagination.

    The suite's learning test and ``scripts/learning_margin.py`` (which measures its margin over seeds and float
    kernels) both build their runs here, so the margin measured is the margin tested.
    """
    return QUICK.with_overrides(
        reward="oracle", imagination="none", predicates=("Go",), eval_predicates=("Go",), epochs=epochs,
        episodes_per_epoch=episodes_per_epoch, reward_update_every=episodes_per_epoch, eval_episodes_per_goal=4,
        seed=seed,
    )
