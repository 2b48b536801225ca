"""Training data of the reward function: a FIFO of final states with the goals said about them, and balanced
batch construction (docs/agent.md, Reward training).

Positives of a goal are the states it was said about; negatives are all other states (a known, non-imagined goal
that was not said is false there). Positives are stored explicitly (CSR, sorted); negatives are the complement and
are sampled without ever listing them: the k-th negative of a goal whose sorted positives are p_0 < p_1 < … is
``k + #{i : p_i − i ≤ k}``, found with one ``searchsorted`` for a whole batch.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch

from imagine_phys.envs.state_layout import STATE_DIM


class RewardMemory:
    """The last ``capacity`` final states (float32) and, per state, which goals the social partner said."""

    def __init__(self, capacity: int = 50_000, state_dim: int = STATE_DIM) -> None:
        if capacity <= 0:
            raise ValueError(f"capacity must be positive, got {capacity}")
        self.capacity = capacity
        self.states = np.zeros((capacity, state_dim), dtype=np.float32)
        self._said = np.zeros((capacity, 16), dtype=bool)
        self._column: dict[str, int] = {}
        self._next = 0
        self._size = 0
        self.total_added = 0

    def __len__(self) -> int:
        return self._size

    @property
    def goals(self) -> tuple[str, ...]:
        """Every goal said at least once since the memory was created (in discovery order)."""
        return tuple(self._column)

    def _columns_for(self, goals: Iterable[str]) -> list[int]:
        cols = []
        for goal in goals:
            col = self._column.get(goal)
            if col is None:
                col = self._column[goal] = len(self._column)
                if col >= self._said.shape[1]:
                    grown = np.zeros((self.capacity, 2 * self._said.shape[1]), dtype=bool)
                    grown[:, : self._said.shape[1]] = self._said
                    self._said = grown
            cols.append(col)
        return cols

    def add(self, states: np.ndarray, descriptions: Sequence[Iterable[str]]) -> None:
        """Append final states (M, state_dim) and, per state, the train descriptions said about it."""
        states = np.asarray(states, dtype=np.float32)
        if states.ndim != 2 or states.shape[1] != self.states.shape[1]:
            raise ValueError(f"states must have shape (M, {self.states.shape[1]}), got {states.shape}")
        if len(descriptions) != len(states):
            raise ValueError(f"{len(states)} states but {len(descriptions)} description lists")
        skip = max(0, len(states) - self.capacity)  # only the newest `capacity` survive
        slots = (self._next + skip + np.arange(len(states) - skip)) % self.capacity
        self.states[slots] = states[skip:]
        self._said[slots] = False
        for slot, said in zip(slots, descriptions[skip:], strict=True):
            cols = self._columns_for(said)  # may grow self._said: index it afterwards
            self._said[slot, cols] = True
        self._next = (self._next + len(states)) % self.capacity
        self._size = min(self.capacity, self._size + len(states))
        self.total_added += len(states)

    def state_dict(self) -> dict[str, Any]:
        """The filled slots and labels (bit-packed) as CPU tensors: ``torch.save`` writes tensors as raw bytes but
        pickles numpy arrays through a slow, inflating text encoding."""
        n = self._size  # the FIFO fills slots 0, 1, … before it wraps: the filled ones are always the first n
        return {
            "capacity": self.capacity,
            "states": torch.from_numpy(self.states[:n].copy()),
            "said_bits": torch.from_numpy(np.packbits(self._said[:n, : len(self._column)], axis=1)),
            "said_columns": self._said.shape[1],
            "goals": list(self._column),
            "next": self._next,
            "total_added": self.total_added,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict` (the capacity and state size must match)."""
        states = _numpy(state["states"]).astype(np.float32, copy=False)
        if state["capacity"] != self.capacity or states.shape[1] != self.states.shape[1]:
            raise ValueError(f"reward memory mismatch: capacity {state['capacity']} × {states.shape[1]} vs "
                             f"{self.capacity} × {self.states.shape[1]}")
        n = len(states)
        self.states = np.zeros_like(self.states)
        self.states[:n] = states
        self._said = np.zeros((self.capacity, int(state["said_columns"])), dtype=bool)
        goals = list(state["goals"])
        bits = _numpy(state["said_bits"]).astype(np.uint8, copy=False)
        self._said[:n, : len(goals)] = np.unpackbits(bits, axis=1, count=len(goals)).astype(bool)
        self._column = {goal: col for col, goal in enumerate(goals)}
        self._next, self._size = int(state["next"]), n
        self.total_added = int(state["total_added"])

    def order(self) -> np.ndarray:
        """Memory slots from the oldest to the newest state."""
        if self._size < self.capacity:
            return np.arange(self._size)
        return (self._next + np.arange(self.capacity)) % self.capacity

    def labels(self, goals: Sequence[str], slots: np.ndarray | None = None) -> np.ndarray:
        """(len(slots), len(goals)) bool: whether each goal was said about each state (unseen goals: False)."""
        slots = self.order() if slots is None else np.asarray(slots)
        out = np.zeros((len(slots), len(goals)), dtype=bool)
        for j, goal in enumerate(goals):
            col = self._column.get(goal)
            if col is not None:
                out[:, j] = self._said[slots, col]
        return out


def _numpy(value: np.ndarray | torch.Tensor) -> np.ndarray:
    """A checkpoint array as numpy (tensors via the CPU, wherever ``map_location`` put them)."""
    return value.cpu().numpy() if isinstance(value, torch.Tensor) else np.asarray(value)


@dataclass(frozen=True)
class GoalExamples:
    """Per-goal positive ids over a fixed set of candidate states; negatives are the complement."""

    slots: np.ndarray
    """(N,) memory slots of the candidate states; examples are positions into this array."""
    pos_ptr: np.ndarray
    """(G + 1,) CSR offsets into ``pos_pos``."""
    pos_pos: np.ndarray
    """Positions of each goal's positives, goal-major, ascending within a goal."""

    @classmethod
    def from_labels(cls, labels: np.ndarray, slots: np.ndarray) -> GoalExamples:
        """From (N, G) bool labels of the states at ``slots``."""
        goal_of, position = np.nonzero(np.asarray(labels, dtype=bool).T)  # goal-major, ascending positions
        counts = np.bincount(goal_of, minlength=labels.shape[1])
        ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        return cls(np.asarray(slots), ptr, position.astype(np.int64))

    @property
    def num_goals(self) -> int:
        return len(self.pos_ptr) - 1

    @property
    def num_positive(self) -> np.ndarray:
        """(G,) positives per goal."""
        return np.diff(self.pos_ptr)

    @property
    def num_negative(self) -> np.ndarray:
        """(G,) negatives per goal."""
        return len(self.slots) - self.num_positive

    def sample(self, goal_ids: np.ndarray, positive: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Uniform example positions of the requested label per slot (every requested label must exist)."""
        goal_ids = np.asarray(goal_ids, dtype=np.int64)
        positive = np.asarray(positive, dtype=bool)
        n_pos, n_neg = self.num_positive[goal_ids], self.num_negative[goal_ids]
        if np.any(positive & (n_pos == 0)) or np.any(~positive & (n_neg == 0)):
            raise ValueError("requested a label a goal has no example of")
        k = (rng.random(len(goal_ids)) * np.where(positive, n_pos, n_neg)).astype(np.int64)
        out = np.empty(len(goal_ids), dtype=np.int64)
        out[positive] = self.pos_pos[self.pos_ptr[goal_ids[positive]] + k[positive]]
        neg = ~positive
        if neg.any():
            stride = len(self.slots) + 1
            goal_of = np.repeat(np.arange(self.num_goals), self.num_positive)
            rank = np.arange(len(self.pos_pos)) - self.pos_ptr[goal_of]
            keys = goal_of * stride + (self.pos_pos - rank)  # sorted: goal-major, non-decreasing p_i − i
            g, kn = goal_ids[neg], k[neg]
            below = np.searchsorted(keys, g * stride + kn, side="right") - self.pos_ptr[g]
            out[neg] = kn + below
        return out


class RewardBatch(NamedTuple):
    """One training batch: which state, which goal, which label, per slot."""

    slots: np.ndarray
    """(S,) memory slots of the states."""
    goal_ids: np.ndarray
    """(S,) indices into the goal list."""
    labels: np.ndarray
    """(S,) float32 1 = the goal was said about the state."""


def build_batch(
    examples: GoalExamples, rng: np.random.Generator, batch_goals: int = 512, positive_ratio: float = 0.2
) -> RewardBatch:
    """Every goal with examples at least once, the rest uniform; per slot a positive with probability
    ``positive_ratio`` (a negative when the goal has no positive, a positive when it has no negative)."""
    n_pos, n_neg = examples.num_positive, examples.num_negative
    usable = np.flatnonzero((n_pos > 0) | (n_neg > 0))
    if usable.size == 0:
        raise ValueError("no goal has any example: the memory is empty")
    extra = max(0, batch_goals - usable.size)
    goal_ids = np.concatenate([rng.permutation(usable), rng.choice(usable, size=extra)])
    positive = rng.random(goal_ids.size) < positive_ratio
    positive = (positive & (n_pos[goal_ids] > 0)) | (n_neg[goal_ids] == 0)
    positions = examples.sample(goal_ids, positive, rng)
    return RewardBatch(examples.slots[positions], goal_ids, positive.astype(np.float32))
