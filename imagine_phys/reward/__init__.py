"""The learned reward function of IMAGINE (docs/agent.md, Reward function): tokenizer, LSTM encoder, MAR/FAR heads,
soft-OR, trainer."""

from imagine_phys.reward.encoder import EmbeddingCache, LanguageEncoder
from imagine_phys.reward.goal_judge import GoalJudge
from imagine_phys.reward.memory import GoalExamples, RewardBatch, RewardMemory, build_batch
from imagine_phys.reward.metrics import macro_f1, per_goal_f1
from imagine_phys.reward.models import (
    FARHead,
    MARHead,
    RewardModel,
    RewardModelConfig,
    RewardOutput,
    binary_reward,
)
from imagine_phys.reward.or_net import OrNet, OrNetConfig, load_or_net, make_or
from imagine_phys.reward.tokenizer import Tokenizer
from imagine_phys.reward.trainer import RewardTrainConfig, RewardTrainer, RewardTrainResult, train_reward

__all__ = [
    "EmbeddingCache",
    "FARHead",
    "GoalExamples",
    "GoalJudge",
    "LanguageEncoder",
    "MARHead",
    "OrNet",
    "OrNetConfig",
    "RewardBatch",
    "RewardMemory",
    "RewardModel",
    "RewardModelConfig",
    "RewardOutput",
    "RewardTrainConfig",
    "RewardTrainResult",
    "RewardTrainer",
    "Tokenizer",
    "binary_reward",
    "build_batch",
    "load_or_net",
    "macro_f1",
    "make_or",
    "per_goal_f1",
    "train_reward",
]
