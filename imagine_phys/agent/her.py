"""Hindsight relabelling guided by a reward function (docs/agent.md, Hindsight relabelling).

For each group of transitions (one original worker's batch, 256 by default) the relabeller draws 50 candidate
goals — half of them imagined once imagination is on — and picks a random half of the rows (``relabel_ratio``) to
relabel. Those rows are scored against every candidate in **one** batched all-pairs call of a
:class:`GoalScorer` (the kept rows never use candidate scores, so they are not computed: half the cost); each
relabelled row takes a uniformly chosen candidate judged reached (reward 0) where one exists, and a uniformly
chosen candidate otherwise (then a negative, reward −1). So a group has ``relabel_ratio`` positives whenever every
relabelled row has a reachable candidate, plus the kept rows that happen to be positive. The kept rows keep the goal
they were sampled under, with the reward computed by the same scorer (one paired call). The reward is judged on
s_{t+1} by default (``reward_on="current"`` uses s_t, as the original did).

Scorers are pluggable: :class:`LearnedRewardScorer` wraps the learned reward (goal embeddings in, probabilities
out); :class:`DescriptionOracleScorer` and :class:`PredicateOracleScorer` use ground truth for ablations. Goal
embeddings are looked up on every call through an ``embed`` callable (e.g. the reward model's embedding cache),
so relabelled batches always carry the encoder's *current* embeddings.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple, Protocol

import numpy as np
import torch

from imagine_phys.agent.ddpg import Batch
from imagine_phys.agent.judgement_cache import JudgementCache
from imagine_phys.agent.replay import ReplaySample
from imagine_phys.envs.state_layout import permute_object_slots, slot_permutation_table

#: (B, 240) states × (C, 100) goal embeddings → (B, C) probabilities (or bool).
AllPairsRewardFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
#: (B, 240) states × (B, 100) goal embeddings → (B,) probabilities (or bool).
PairedRewardFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
#: (B, 240) states × C goal strings → (B, C) probabilities (or bool).
NamedRewardFn = Callable[[torch.Tensor, Sequence[str]], torch.Tensor]
#: Goal strings → (G, 100) embeddings (no gradient).
Embedder = Callable[[Sequence[str]], torch.Tensor]


class RewardOn(str, Enum):
    """Which state of a transition the relabelling reward judges."""

    NEXT = "next"
    """s_{t+1}: the state the action led to (our default)."""
    CURRENT = "current"
    """s_t (the original's choice)."""


@dataclass(frozen=True)
class HERConfig:
    """Hindsight relabelling parameters (docs/agent.md, Hindsight relabelling)."""

    n_candidates: int = 50
    """Candidate goals scored per group of transitions."""
    relabel_ratio: float = 0.5
    """Fraction of each group relabelled towards a reached candidate (positive when one exists)."""
    imagined_fraction: float = 0.5
    """Fraction of candidates drawn from the imagined goals when there are any."""
    reward_on: RewardOn = RewardOn.NEXT
    """Judge the reward on s_{t+1} (``next``) or s_t (``current``)."""
    group_size: int = 256
    """Transitions sharing one candidate draw (the original: each worker's batch of 256)."""
    shuffle_slots: bool = False
    """Randomly permute object slots of each transition (s_t and s_{t+1} alike): an augmentation for FA nets."""
    threshold: float = 0.5
    """A probability above this counts as 'goal reached'."""
    cache_judgements: bool = False
    """Training loops: keep the reward's judgements of sampled transitions until the next reward update
    (:mod:`imagine_phys.agent.judgement_cache`): the same relabelled batches, fewer reward calls while the replay
    is small; off by default, since with a large replay it saves too little to pay for itself (docs/agent.md,
    Judgement cache)."""
    relabel_every_row: bool = False
    """Relabel every row, as the original did: up to ``relabel_ratio`` of a group take a candidate judged reached,
    every other row a candidate judged *not* reached (a row for which every candidate is reached keeps its goal).
    Off: a random ``relabel_ratio`` of rows is relabelled and the others keep the goal they were sampled under."""


class GoalScorer(Protocol):
    """Judges whether states reach goals; given both goal strings and their current embeddings."""

    def all_pairs(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        """(B, 240) states × C goals → (B, C) bool."""
        ...

    def paired(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        """(B, 240) states with one goal each → (B,) bool."""
        ...


@dataclass(frozen=True)
class LearnedRewardScorer:
    """The learned reward as a scorer: ``reward_fn`` on all pairs, ``paired_fn`` (optional) on paired rows.

    Without ``paired_fn``, paired rows are scored by an all-pairs call over the distinct goals of the rows.
    """

    reward_fn: AllPairsRewardFn
    paired_fn: PairedRewardFn | None = None
    threshold: float = 0.5
    bf16: bool = False
    """Evaluate under bfloat16 autocast."""
    by_name: NamedRewardFn | None = None
    """The same reward on all pairs by goal strings (e.g. the reward's ``GoalJudge``, which folds each goal's gates
    once per version of the weights): the judgement cache's many small calls on subsets of the same goals use it."""

    def _context(self) -> object:
        return torch.autocast("cpu", dtype=torch.bfloat16) if self.bf16 else nullcontext()

    def all_pairs(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        """(B, C) bool: reward probability > threshold."""
        with torch.no_grad(), self._context():  # type: ignore[attr-defined]
            return _reached(self.reward_fn(states, embeddings), self.threshold)

    def all_pairs_by_name(self, states: torch.Tensor, goals: Sequence[str]) -> torch.Tensor:
        """(B, C) bool from ``by_name`` (which must be set)."""
        if self.by_name is None:
            raise ValueError("this scorer has no by_name reward: pass embeddings to all_pairs instead")
        with torch.no_grad(), self._context():  # type: ignore[attr-defined]
            return _reached(self.by_name(states, goals), self.threshold)

    def paired(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        """(B,) bool for one goal per state."""
        if self.paired_fn is None:
            return _paired_via_all_pairs(self, states, goals, embeddings)
        with torch.no_grad(), self._context():  # type: ignore[attr-defined]
            return _reached(self.paired_fn(states, embeddings), self.threshold)


@dataclass(frozen=True)
class DescriptionOracleScorer:
    """Ground-truth scorer from symbolic descriptions: ``describe(states)`` gives each state's satisfied goals."""

    describe: Callable[[np.ndarray], Sequence[Collection[str]]]

    def all_pairs(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        """(B, C) bool: goal c is among state b's descriptions."""
        descriptions = self.describe(states.numpy())
        table = np.array([[g in d for g in goals] for d in descriptions], dtype=bool).reshape(len(descriptions), -1)
        return torch.from_numpy(table)

    def paired(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        """(B,) bool."""
        descriptions = self.describe(states.numpy())
        return torch.tensor([g in d for g, d in zip(goals, descriptions, strict=True)], dtype=torch.bool)


@dataclass(frozen=True)
class PredicateOracleScorer:
    """Ground-truth scorer from a per-goal boolean function of states: ``predicate(states, goal) -> (B,) bool``."""

    predicate: Callable[[np.ndarray, str], np.ndarray]

    def all_pairs(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        """(B, C) bool, one predicate call per candidate goal."""
        array = states.numpy()
        columns = [np.asarray(self.predicate(array, g), dtype=bool) for g in goals]
        return torch.from_numpy(np.stack(columns, axis=1) if columns else np.zeros((len(array), 0), dtype=bool))

    def paired(self, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor) -> torch.Tensor:
        """(B,) bool, one predicate call per distinct goal."""
        names = np.asarray(goals, dtype=object)
        out = np.zeros(len(names), dtype=bool)
        array = states.numpy()
        for goal in dict.fromkeys(names.tolist()):
            rows = np.flatnonzero(names == goal)
            out[rows] = np.asarray(self.predicate(array[rows], goal), dtype=bool)
        return torch.from_numpy(out)


def _reached(scores: torch.Tensor, threshold: float) -> torch.Tensor:
    return scores if scores.dtype == torch.bool else scores.float() > threshold


def _paired_via_all_pairs(
    scorer: GoalScorer, states: torch.Tensor, goals: Sequence[str], embeddings: torch.Tensor
) -> torch.Tensor:
    """Paired scores from an all-pairs call over the distinct goals (cost B × distinct goals)."""
    names = np.asarray(goals, dtype=object)
    distinct, first, inverse = np.unique(names, return_index=True, return_inverse=True)
    table = scorer.all_pairs(states, list(distinct), embeddings[torch.from_numpy(first)])
    return table[torch.arange(len(names)), torch.from_numpy(inverse.reshape(-1))]


class EmbeddingTable:
    """A fixed name → embedding table usable as an :data:`Embedder` (tests, ablations, frozen encoders)."""

    def __init__(self, names: Sequence[str], vectors: torch.Tensor) -> None:
        if len(names) != vectors.shape[0]:
            raise ValueError(f"{len(names)} names for {vectors.shape[0]} vectors")
        self.row = {name: k for k, name in enumerate(names)}
        self.vectors = vectors.detach().float()

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, torch.Tensor]) -> EmbeddingTable:
        """Build from ``{goal: (D,) tensor}``."""
        return cls(list(mapping), torch.stack([torch.as_tensor(v) for v in mapping.values()]))

    def __call__(self, goals: Sequence[str]) -> torch.Tensor:
        """(G, D) embeddings of ``goals``; KeyError names a missing goal."""
        try:
            rows = [self.row[g] for g in goals]
        except KeyError as err:
            raise KeyError(f"no embedding for goal {err.args[0]!r}") from None
        return self.vectors[torch.as_tensor(rows, dtype=torch.long)]


class HERInfo(NamedTuple):
    """What a relabelled batch is made of."""

    goals: np.ndarray
    """(B,) object array: the goal string each row ends up with."""
    relabelled: np.ndarray
    """(B,) bool: the row took a candidate goal."""
    positive: np.ndarray
    """(B,) bool: reward 0 (goal judged reached)."""
    positive_available: np.ndarray
    """(B,) bool: some candidate was judged reached for this row (relabelled rows only; False for kept rows)."""


def draw_candidates(
    known: Sequence[str], imagined: Sequence[str], n: int, imagined_fraction: float, rng: np.random.Generator
) -> list[str]:
    """``n`` candidate goals: ``round(n · imagined_fraction)`` from ``imagined`` (if any), the rest from ``known``.

    Drawn uniformly without replacement where the list is long enough, with replacement otherwise.
    """
    if not known and not imagined:
        raise ValueError("no goals to draw candidates from")
    n_imagined = round(n * imagined_fraction) if imagined else 0
    if not known:
        n_imagined = n
    picks: list[str] = []
    for pool, k in ((known, n - n_imagined), (imagined, n_imagined)):
        if k:
            idx = rng.choice(len(pool), size=k, replace=len(pool) < k)
            picks.extend(pool[i] for i in idx)
    return picks


def _shuffle_slots(obs: torch.Tensor, next_obs: torch.Tensor, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
    perms = torch.from_numpy(rng.integers(0, len(slot_permutation_table()[0]), size=obs.shape[0]))
    return permute_object_slots(obs, perms), permute_object_slots(next_obs, perms)


def _relabel_every_row(
    start: int,
    n_rows: int,
    candidates: list[str],
    score: Callable[[np.ndarray, list[str], torch.Tensor], np.ndarray],
    embed: Embedder,
    config: HERConfig,
    rng: np.random.Generator,
    out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    goal_emb: torch.Tensor,
) -> None:
    """One group relabelled the original's way (``HERConfig.relabel_every_row``), written into ``out`` in place.

    Every row is scored against every candidate; a uniformly chosen ``relabel_ratio`` of the rows that reach some
    candidate take a uniformly chosen reached one (positives), every other row a uniformly chosen unreached one
    (negatives); rows that reach every candidate keep their goal. The original scanned its (shuffled) rows in order
    for positives and could reuse a row as a negative as well; here each row appears once.
    """
    relabelled, positive, available, final_names = out
    rows = np.arange(start, start + n_rows)
    cand_emb = embed(candidates).detach()
    reached = score(rows, candidates, cand_emb)  # (n_rows, C)
    has_positive = reached.any(axis=1)
    positive_rows = rng.permutation(np.flatnonzero(has_positive))[: round(config.relabel_ratio * n_rows)]
    as_positive = np.zeros(n_rows, dtype=bool)
    as_positive[positive_rows] = True
    # a uniformly random candidate among those with the wanted outcome (reached for positives, not for the others)
    wanted = np.where(as_positive[:, None], reached, ~reached)
    choice = np.argmax(rng.random(reached.shape) + wanted, axis=1)
    takes = wanted.any(axis=1)
    local = np.flatnonzero(takes)
    relabelled[rows[local]] = True
    positive[rows[local]] = as_positive[local]
    available[rows] = has_positive
    final_names[rows[local]] = np.asarray(candidates, dtype=object)[choice[local]]
    goal_emb[torch.from_numpy(rows[local])] = cand_emb[torch.from_numpy(choice[local])].to(goal_emb.dtype)


def relabel(
    sample: ReplaySample,
    goal_names: Sequence[str],
    *,
    scorer: GoalScorer,
    embed: Embedder,
    known: Sequence[str],
    imagined: Sequence[str] = (),
    rng: np.random.Generator,
    config: HERConfig = HERConfig(),
    cache: JudgementCache | None = None,
    expected_asks: np.ndarray | None = None,
) -> tuple[Batch, HERInfo]:
    """Turn a replay sample into a DDPG :class:`Batch` with hindsight goals and rewards (see the module docstring).

    ``goal_names`` maps ``sample.goal_ids`` to strings (``EpisodeReplay.goal_names``); ``known`` and ``imagined``
    are the current goal lists candidates are drawn from (pass no imagined goals before the imagination onset).
    With a ``cache`` (cleared by the caller whenever the scorer changes), candidate judgements of transitions already
    judged are read from it instead of being scored again: the same batch, fewer reward calls.
    ``expected_asks`` (B,): how often each row's transition is expected to be asked for before the cache is
    cleared, which lets the cache judge often-drawn transitions on every goal at once
    (:meth:`JudgementCache.judge`).
    """
    if not 0.0 <= config.relabel_ratio <= 1.0:
        raise ValueError(f"relabel_ratio must be in [0, 1], got {config.relabel_ratio}")
    obs = torch.from_numpy(np.ascontiguousarray(sample.obs, dtype=np.float32))
    next_obs = torch.from_numpy(np.ascontiguousarray(sample.next_obs, dtype=np.float32))
    if config.shuffle_slots:
        obs, next_obs = _shuffle_slots(obs, next_obs, rng)
    on_next = RewardOn(config.reward_on) is RewardOn.NEXT
    judged = next_obs if on_next else obs
    batch_size = obs.shape[0]
    judged_steps = sample.t + 1 if on_next else sample.t

    def cache_judge(states: torch.Tensor, goals: Sequence[str]) -> np.ndarray:
        """The cache's reward calls: by goal strings where the scorer offers it, else through the embeddings."""
        if isinstance(scorer, LearnedRewardScorer) and scorer.by_name is not None:
            return scorer.all_pairs_by_name(states, goals).numpy()
        return scorer.all_pairs(states, goals, embed(goals).detach()).numpy()

    def score(rows: np.ndarray, candidates: list[str], cand_emb: torch.Tensor) -> np.ndarray:
        """(len(rows), C) bool: the rows' judged states against the candidates (from the cache where it has them)."""
        rows_t = torch.from_numpy(rows)
        if cache is None or config.shuffle_slots:  # shuffled slots: the judged state is not the stored one
            return scorer.all_pairs(judged[rows_t], candidates, cand_emb).numpy()
        return cache.judge(sample.episode_ids[rows], judged_steps[rows], judged[rows_t], candidates, cache_judge,
                           None if expected_asks is None else expected_asks[rows])

    # The goals the transitions were sampled under, embedded once per distinct goal.
    distinct, inverse = np.unique(sample.goal_ids, return_inverse=True)
    names = np.asarray(goal_names, dtype=object)
    sampled_names = names[sample.goal_ids]
    goal_emb = embed(list(names[distinct])).detach()[torch.from_numpy(inverse.reshape(-1))]

    relabelled = np.zeros(batch_size, dtype=bool)
    positive = np.zeros(batch_size, dtype=bool)
    available = np.zeros(batch_size, dtype=bool)
    final_names = sampled_names.copy()
    for start in range(0, batch_size, config.group_size):
        n_rows = min(config.group_size, batch_size - start)
        if config.relabel_every_row:
            candidates = draw_candidates(known, imagined, config.n_candidates, config.imagined_fraction, rng)
            _relabel_every_row(start, n_rows, candidates, score, embed, config, rng,
                               (relabelled, positive, available, final_names), goal_emb)
            continue
        chosen = np.sort(rng.permutation(n_rows)[: round(config.relabel_ratio * n_rows)]) + start
        candidates = draw_candidates(known, imagined, config.n_candidates, config.imagined_fraction, rng)
        if chosen.size == 0:
            continue
        cand_emb = embed(candidates).detach()
        chosen_t = torch.from_numpy(chosen)
        # Only relabelled rows need candidate scores: one all-pairs call on them.
        reached = score(chosen, candidates, cand_emb)  # (n_chosen, C)
        # A uniformly random reached candidate where one exists, else a uniformly random candidate.
        choice = np.argmax(rng.random(reached.shape) + reached, axis=1)
        relabelled[chosen] = True
        positive[chosen] = reached[np.arange(chosen.size), choice]
        available[chosen] = reached.any(axis=1)
        final_names[chosen] = np.asarray(candidates, dtype=object)[choice]
        goal_emb[chosen_t] = cand_emb[torch.from_numpy(choice)].to(goal_emb.dtype)

    kept = np.flatnonzero(~relabelled)
    if kept.size:
        kept_t = torch.from_numpy(kept)
        positive[kept] = scorer.paired(judged[kept_t], list(sampled_names[kept]), goal_emb[kept_t]).numpy()
    reward = torch.from_numpy(positive.astype(np.float32) - 1.0)
    action = torch.from_numpy(np.ascontiguousarray(sample.action, dtype=np.float32))
    batch = Batch(obs=obs, goal_emb=goal_emb, action=action, reward=reward, next_obs=next_obs)
    return batch, HERInfo(final_names, relabelled, positive, available)


__all__ = [
    "AllPairsRewardFn",
    "DescriptionOracleScorer",
    "Embedder",
    "EmbeddingTable",
    "GoalScorer",
    "HERConfig",
    "HERInfo",
    "LearnedRewardScorer",
    "NamedRewardFn",
    "PairedRewardFn",
    "PredicateOracleScorer",
    "RewardOn",
    "draw_candidates",
    "relabel",
]
