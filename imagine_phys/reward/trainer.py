"""Supervised training of the reward function on (final state, descriptions) data (docs/agent.md, Reward training).

One call of :meth:`RewardTrainer.fit` is one reward update of IMAGINE: up to ``max_epochs`` epochs of
``batches_per_epoch`` balanced batches (BCE, Adam), with early stopping on the macro-F1 of a held-out slice of the
most recent states and the best weights restored. The validation score is also taken before the first epoch
(epoch 0), so an update that never improves leaves the weights as they were. Data come in as arrays and
description lists through :class:`~imagine_phys.reward.memory.RewardMemory`; nothing here knows the env.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch
from torch import nn

from imagine_phys.envs.observation import GRIPPER_INDEX as GRIPPER
from imagine_phys.envs.observation import frame_size
from imagine_phys.envs.state_layout import permute_object_slots, slot_permutation_table
from imagine_phys.reward.memory import GoalExamples, RewardBatch, RewardMemory, build_batch
from imagine_phys.reward.metrics import per_goal_f1
from imagine_phys.reward.models import RewardModel

logger = logging.getLogger(__name__)
FRAME_DIM = frame_size()  # o_t; s_t = [o_t, o_t - o_0]


@dataclass(frozen=True)
class RewardTrainConfig:
    """Hyper-parameters of one reward update."""

    batch_goals: int = 512
    """Goal slots per batch (raised to the number of goals if there are more)."""
    positive_ratio: float = 0.2
    """Probability that a slot holds a positive example."""
    lr: float = 1e-3
    """Adam learning rate."""
    max_epochs: int = 100
    """Upper bound on epochs per update."""
    batches_per_epoch: int = 200
    """Batches per epoch."""
    patience: int = 15
    """Stop after this many epochs without a better validation score."""
    val_recent: int = 1200
    """The held-out slice is drawn from this many most recent states."""
    val_fraction: float = 0.2
    """Fraction of those recent states held out (uniformly, seeded); the rest is trained on."""
    threshold: float = 0.5
    """Probability above which a goal counts as reached (F1)."""
    shuffle_slots: bool = False
    """Randomly permute object slots of each training state (for FAR, which could exploit slot order)."""
    seed: int = 0
    """Seed of the split and the batch sampling."""
    keep_optimizer: bool = False
    """Training loops: keep one Adam (moments and step count) across reward updates, as the original did, instead of
    a fresh one per update."""
    gripper_flip: float = 0.0
    """Probability that a training state's gripper is flipped (closed ↔ open, its delta to ``s_0`` kept consistent)
    before the step. No description depends on the gripper, so this keeps every label; it stops the gripper from
    standing in for the held flag where "closed ⇔ an object is held" holds exactly, as on the physics backend
    (docs/results/physics_reward.md)."""

    restarts: int = 0
    """Fits from fresh weights (and a fresh Adam) after the first, each made only while the best validation score so
    far is below ``restart_below``; the fit with the best score is kept. Training can stall from one initialisation
    and not from another, and this choice uses the validation split only (docs/agent.md, Reward training)."""
    restart_below: float = 1.0
    """The validation score under which another fit is made (with ``restarts`` left): the default 1 restarts
    until the budget is spent, so ``restarts = N - 1`` keeps the best of N fits."""
    restart_encoder: bool = True
    """Whether a restart also starts the goal encoder afresh. With False it starts from the encoder the update began
    with, and only the head (attention, MLP) is new. In co-training the policy reads that encoder's embeddings, and a
    kept restart with a new encoder changes every goal's embedding at once: on the kinematic study's seed 3, SR train
    fell from 0.60 to 0.12 in the epoch of an update that ran restarts and improved its score
    (docs/results/imagination_study/kinematic_restarts/)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.gripper_flip <= 1.0:
            raise ValueError(f"RewardTrainConfig.gripper_flip is a probability in [0, 1], got {self.gripper_flip}")
        if self.restarts < 0:
            raise ValueError(f"RewardTrainConfig.restarts counts extra fits, so it is at least 0: got {self.restarts}")


@dataclass(frozen=True)
class RewardTrainResult:
    """What one update did."""

    epochs: int
    """Epochs trained."""
    best_epoch: int
    """Epoch whose weights were restored (0 = the weights before the update)."""
    best_score: float
    """Validation score at ``best_epoch`` (macro-F1 unless a custom evaluation was given)."""
    history: tuple[float, ...]
    """Validation score after each epoch, index 0 = before training."""
    losses: tuple[float, ...]
    """Mean training loss of each epoch (index 0 is NaN)."""
    per_goal_f1: dict[str, float]
    """Validation F1 per goal at the restored weights (NaN: no positive and none predicted)."""
    stopped_early: bool
    """Whether training stopped before ``max_epochs`` (patience or deadline)."""
    stopped_by: str = "max_epochs"
    """Why it stopped: ``max_epochs``, ``patience`` or ``time`` (the ``deadline`` passed)."""
    fit_scores: tuple[float, ...] = ()
    """Best validation score of each fit, the first from the weights the update started with, then each restart."""
    kept_fit: int = 0
    """Index in ``fit_scores`` of the fit whose weights were kept (0: no restart won)."""


def flip_gripper(states: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """A copy of (B, 240) ``states`` whose gripper (±1) is flipped in ``rows`` (B,) bool, with its delta to the
    initial gripper recomputed, so the state stays one the env could show."""
    out = states.clone()
    gripper, delta = out[:, GRIPPER], out[:, FRAME_DIM + GRIPPER]
    initial = gripper - delta
    flipped = torch.where(rows, -gripper, gripper)
    out[:, GRIPPER], out[:, FRAME_DIM + GRIPPER] = flipped, flipped - initial
    return out


def split_recent(
    memory: RewardMemory, config: RewardTrainConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(train slots, validation slots): validation = ``val_fraction`` of the ``val_recent`` newest states."""
    order = memory.order()
    recent = order[-config.val_recent :] if config.val_recent > 0 else order[:0]
    n_val = math.floor(config.val_fraction * len(recent))
    val = np.sort(rng.choice(recent, size=n_val, replace=False)) if n_val else recent[:0]
    train = np.setdiff1d(order, val, assume_unique=True)
    return train, val


class RewardTrainer:
    """Trains a :class:`RewardModel` in place; keeps its Adam state across updates."""

    def __init__(self, model: RewardModel, config: RewardTrainConfig = RewardTrainConfig()) -> None:
        self.model = model
        self.config = config
        self.optimizer = torch.optim.Adam(model.trainable_parameters(), lr=config.lr)
        self.rng = np.random.default_rng(config.seed)
        self.steps = 0

    def train_step(self, states: torch.Tensor, onehot: torch.Tensor, batch: RewardBatch) -> float:
        """One Adam step of BCE on a batch; ``states`` is the whole memory as a tensor, ``onehot`` every goal."""
        model = self.model
        x = states[torch.from_numpy(batch.slots)].to(model.device)
        if self.config.shuffle_slots:
            perms = torch.from_numpy(self.rng.integers(len(slot_permutation_table()[0]), size=len(x)))
            x = permute_object_slots(x, perms.to(x.device))
        if self.config.gripper_flip > 0:
            x = flip_gripper(x, torch.from_numpy(self.rng.random(len(x)) < self.config.gripper_flip).to(x.device))
        h = model.encoder(onehot)[torch.from_numpy(batch.goal_ids).to(model.device)]
        prob = model.head(x, h).prob
        target = torch.from_numpy(batch.labels).to(model.device)
        loss = nn.functional.binary_cross_entropy(prob.clamp(1e-6, 1 - 1e-6), target)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.steps += 1
        return loss.item()

    def validation_f1(self, states: np.ndarray, labels: np.ndarray, goals: list[str]) -> np.ndarray:
        """(G,) per-goal F1 of the current weights on held-out states."""
        with torch.no_grad():
            emb = self.model.encode_with_grad(goals)
            prob = self.model.prob_all(states, emb)
        return per_goal_f1((prob > self.config.threshold).cpu().numpy(), labels)

    def fit(
        self,
        memory: RewardMemory,
        known_goals: Iterable[str],
        *,
        evaluate: Callable[[RewardModel], float] | None = None,
        on_epoch_end: Callable[[int, float, RewardModel], None] | None = None,
        deadline: float | None = None,
    ) -> RewardTrainResult:
        """One reward update on ``memory`` for the known (non-imagined) goals.

        Args:
            memory: final states and the descriptions said about them.
            known_goals: goals whose absence from a state's descriptions makes it a negative.
            evaluate: replaces the validation macro-F1 as the early-stopping score (higher is better).
            on_epoch_end: called with (epoch, score, model) after every epoch, epoch 0 included.
            deadline: a ``time.perf_counter()`` value; training stops after the epoch that passes it (best weights
                are still restored), so a wall-clock budget can cap an update.

        With no held-out state (a tiny memory) and no ``evaluate``, every epoch runs and the last weights stay.
        """
        cfg = self.config
        goals = sorted(set(known_goals))
        if not goals or len(memory) == 0:
            raise ValueError("reward training needs at least one known goal and one state in memory")
        train, val = split_recent(memory, cfg, self.rng)
        data = _FitData(
            examples=GoalExamples.from_labels(memory.labels(goals, train), train),
            states=torch.from_numpy(memory.states),
            onehot=self.model.tokenizer.encode(goals, self.model.config.unknown, device=self.model.device),
            val_states=memory.states[val],
            val_labels=memory.labels(goals, val),
            goals=goals,
        )
        encoder_at_start = ({k: v.detach().clone() for k, v in self.model.encoder.state_dict().items()}
                            if cfg.restarts and not cfg.restart_encoder else None)
        best, best_state = self._fit_once(data, evaluate, on_epoch_end, deadline)
        scores, kept = [best.best_score], 0
        for restart in range(1, cfg.restarts + 1):
            out_of_time = deadline is not None and time.perf_counter() >= deadline
            if out_of_time or not _below(best.best_score, cfg.restart_below):
                break
            kept_optimizer = _copy_state(self.optimizer.state_dict())
            self.model.load_state_dict(_fresh_weights(self.model, int(self.rng.integers(2**31))))
            if encoder_at_start is not None:  # the head only: the encoder goes on from where the update began
                self.model.encoder.load_state_dict(encoder_at_start)
            self.optimizer = torch.optim.Adam(self.model.trainable_parameters(), lr=cfg.lr)
            result, state = self._fit_once(data, evaluate, on_epoch_end, deadline)
            scores.append(result.best_score)
            logger.info("reward restart %d: best %.3f (best so far %.3f)", restart, result.best_score, best.best_score)
            if _better(result.best_score, best.best_score):
                best, best_state, kept = result, state, restart
            else:  # the earlier fit stays, with the Adam state it trained with
                self.optimizer.load_state_dict(kept_optimizer)
        self.model.load_state_dict(best_state)
        self.model.mark_updated()
        logger.info("reward update: %d epochs, best %.3f at epoch %d", best.epochs, best.best_score, best.best_epoch)
        return replace(best, fit_scores=tuple(scores), kept_fit=kept)

    def _fit_once(
        self,
        data: _FitData,
        evaluate: Callable[[RewardModel], float] | None,
        on_epoch_end: Callable[[int, float, RewardModel], None] | None,
        deadline: float | None,
    ) -> tuple[RewardTrainResult, dict[str, torch.Tensor]]:
        """Epochs from the current weights with early stopping; returns the result and the best weights."""
        cfg = self.config

        def score() -> tuple[float, np.ndarray]:
            f1 = (self.validation_f1(data.val_states, data.val_labels, data.goals) if len(data.val_states)
                  else np.full(len(data.goals), np.nan))
            if evaluate is not None:
                return float(evaluate(self.model)), f1
            defined = f1[~np.isnan(f1)]
            return (float(defined.mean()) if defined.size else float("nan")), f1

        best_score, best_f1 = score()
        best_state = _snapshot(self.model)
        best_epoch, history, losses = 0, [best_score], [float("nan")]
        if on_epoch_end is not None:
            on_epoch_end(0, best_score, self.model)
        epoch, stopped_by = 0, "max_epochs"
        for epoch in range(1, cfg.max_epochs + 1):
            epoch_losses = [
                self.train_step(data.states, data.onehot,
                                build_batch(data.examples, self.rng, cfg.batch_goals, cfg.positive_ratio))
                for _ in range(cfg.batches_per_epoch)
            ]
            current, f1 = score()
            history.append(current)
            losses.append(float(np.mean(epoch_losses)))
            if on_epoch_end is not None:
                on_epoch_end(epoch, current, self.model)
            if math.isnan(best_score) or current > best_score:
                best_score, best_f1, best_epoch, best_state = current, f1, epoch, _snapshot(self.model)
            elif epoch - best_epoch >= cfg.patience:
                stopped_by = "patience"
                break
            if deadline is not None and time.perf_counter() >= deadline and epoch < cfg.max_epochs:
                stopped_by = "time"
                break
        result = RewardTrainResult(
            epochs=epoch,
            best_epoch=best_epoch,
            best_score=best_score,
            history=tuple(history),
            losses=tuple(losses),
            per_goal_f1=dict(zip(data.goals, best_f1.tolist(), strict=True)),
            stopped_early=epoch < cfg.max_epochs,
            stopped_by=stopped_by,
        )
        return result, best_state


@dataclass(frozen=True)
class _FitData:
    """What every fit of one update shares: the training examples, the memory as a tensor, the validation split."""

    examples: GoalExamples
    states: torch.Tensor
    onehot: torch.Tensor
    val_states: np.ndarray
    val_labels: np.ndarray
    goals: list[str]


def _below(score: float, floor: float) -> bool:
    """Whether a fit's score calls for another fit (an undefined score does)."""
    return math.isnan(score) or score < floor


def _better(score: float, best: float) -> bool:
    """Whether a restart's score beats the best so far (a defined score beats an undefined one)."""
    return not math.isnan(score) and (math.isnan(best) or score > best)


def _fresh_weights(model: RewardModel, seed: int) -> dict[str, torch.Tensor]:
    """The weights of a newly initialised model like ``model`` (seeded), its frozen OR net included."""
    fresh = RewardModel(replace(model.config, seed=seed), or_module=getattr(model.head, "or_module", None),
                        tokenizer=model.tokenizer)
    return fresh.to(model.device).state_dict()


def _copy_state(state: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of an optimizer's state dict (its tensors cloned)."""
    return copy.deepcopy(state)


def _snapshot(model: nn.Module) -> dict[str, torch.Tensor]:
    """A detached copy of a model's weights."""
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def train_reward(
    model: RewardModel,
    memory: RewardMemory,
    known_goals: Iterable[str],
    config: RewardTrainConfig = RewardTrainConfig(),
    *,
    evaluate: Callable[[RewardModel], float] | None = None,
    on_epoch_end: Callable[[int, float, RewardModel], None] | None = None,
    deadline: float | None = None,
) -> RewardTrainResult:
    """One reward update with a fresh Adam (see :meth:`RewardTrainer.fit` for ``evaluate``/``on_epoch_end``)."""
    return RewardTrainer(model, config).fit(
        memory, known_goals, evaluate=evaluate, on_epoch_end=on_epoch_end, deadline=deadline
    )
