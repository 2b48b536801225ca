"""The schedule of Algorithm 1 (:class:`LoopConfig`), apart from the torch-backed configs of the parts it drives.

Plain Python (no torch), so the ``imagine-phys train`` parser derives its flags from these fields and their
docstrings without importing the networks; :mod:`imagine_phys.training.config` re-exports it beside them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from grammar.imagination import Method
from imagine_phys.envs.registry import BackendName

__all__ = ["IMAGINATION_METHODS", "NO_IMAGINATION", "BackendName", "LoopConfig", "RewardKind"]

RewardKind = Literal["learned", "oracle"]
#: ``LoopConfig.imagination`` that turns goal imagination off.
NO_IMAGINATION = "none"
#: Every ``LoopConfig.imagination`` (and ``--imagination`` choice): off, or one of the grammar's imagination methods.
IMAGINATION_METHODS: tuple[str, ...] = (NO_IMAGINATION, *(method.value for method in Method))


@dataclass(frozen=True)
class LoopConfig:
    """The schedule of Algorithm 1: what is collected, how often everything is updated, what is evaluated."""

    seed: int = 0
    """Seeds every generator of the run (envs, goals, exploration, replay, networks)."""
    backend: BackendName = BackendName.KINEMATIC
    """Playground dynamics: the original kinematic rules or pymunk physics."""
    epochs: int = 167
    """Epochs to train (100k episodes in the paper)."""
    episodes_per_epoch: int = 600
    """Episodes collected per epoch: a positive multiple of the ``episodes_per_cycle``-episode cycle."""
    episodes_per_cycle: int = 12
    """Arenas stepped together; one cycle = one episode in each, then the policy updates."""
    updates_per_cycle: int = 50
    """Policy updates after each cycle."""
    batch_size: int = 1536
    """Transitions per policy update (6 workers × 256, gradients summed, in the original)."""
    noise_eps: float = 0.2
    """Std of the Gaussian action noise while exploring."""
    random_eps: float = 0.3
    """Probability of a uniform random action while exploring."""
    greedy_cycle_fraction: float = 0.1
    """Fraction of cycles that act greedily."""
    reward: RewardKind = "learned"
    """Learned reward (the IMAGINE agent) or the oracle (social-partner rules on states) for ablations."""
    reward_update_every: int = 1200
    """Episodes between two reward-function updates."""
    first_reward_update: int | None = 600
    """Episodes before the first reward-function update (the original: 600); None: ``reward_update_every``."""
    policy_updates_wait_for_reward: bool = True
    """No policy update before the reward's first training (the original): an untrained reward says yes to most
    goals, so earlier updates learn from wrong labels."""
    imagination: str = "cgh"
    """Goal imagination heuristic: none, cgh, low_coverage, low_precision, oracle or random."""
    imagination_from_epoch: int = 10
    """Epochs completed before the agent imagines goals (the paper's early onset)."""
    imagined_goal_probability: float = 0.5
    """Once imagination has started, the probability that an episode pursues an imagined goal."""
    imagined_goals_per_episode: int = 50
    """Imagined goals (drawn at random each cycle) that each new episode's final state is tested against before it
    is indexed under those judged reached (the original: 50); 0: all of them."""
    reindex_on_imagination: bool = False
    """Also index every stored episode under newly imagined goals judged reached (the original does not)."""
    eval_episodes_per_goal: int = 1
    """Greedy evaluation episodes per train/test goal at the end of each epoch (0: no evaluation)."""
    predicates: tuple[str, ...] = ("Go", "Grasp", "Grow")
    """Predicates whose goals the social partner describes (a subset focuses a run, e.g. Go only for tests)."""
    eval_predicates: tuple[str, ...] = ("Go", "Grasp", "Grow")
    """Evaluate only the train/test goals of these predicates (all by default)."""
    checkpoint_every: int = 1
    """Epochs between checkpoints."""
    device: str = "cpu"
    """torch device for the networks: cpu or cuda."""

    def __post_init__(self) -> None:
        if self.imagination not in IMAGINATION_METHODS:
            raise ValueError(f"unknown imagination {self.imagination!r}: choose {', '.join(IMAGINATION_METHODS)}")
        _at_least(self, 1, "epochs", "episodes_per_cycle", "batch_size", "reward_update_every", "checkpoint_every")
        _at_least(self, 0, "seed", "updates_per_cycle", "imagination_from_epoch", "eval_episodes_per_goal",
                  "imagined_goals_per_episode")
        if self.first_reward_update is not None:
            _at_least(self, 1, "first_reward_update")
        cycle = self.episodes_per_cycle
        if self.episodes_per_epoch < cycle or self.episodes_per_epoch % cycle:
            raise ValueError(f"episodes_per_epoch must be a positive multiple of the {cycle}-episode cycle "
                             f"({cycle}, {2 * cycle}, ...); got {self.episodes_per_epoch}")

    @property
    def cycles_per_epoch(self) -> int:
        return self.episodes_per_epoch // self.episodes_per_cycle

    @property
    def first_reward_update_at(self) -> int:
        """Episode count of the first reward update."""
        return self.reward_update_every if self.first_reward_update is None else self.first_reward_update


def _at_least(config: LoopConfig, low: int, *names: str) -> None:
    """Refuse a field below ``low``, saying what is allowed (a negative epoch count would train nothing)."""
    for name in names:
        value = getattr(config, name)
        if not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer of at least {low}; got {value!r}")
