"""Ground-truth goal judgement from observations alone (the oracle reward of ablations and debugging).

An observation holds everything the description rules need for goals: the agent's position, each object's type
(one-hot), color (its RGB), held flag, size and size change since the start (the Δ half). So the oracle judges any
batch of stored states against any goals with the same encoded rules as the env's reward (``goal_check``).
Strings the grammar rejects (imagined goals such as ``Grasp red blue thing``) are never satisfied.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from grammar.descriptions import GROWTH_EPSILON
from grammar.goals import GoalError
from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.envs.observation import (
    BODY_SIZE,
    HELD_INDEX,
    RGB_SLICE,
    SIZE_INDEX,
    TYPE_SLICE,
    frame_size,
)
from imagine_phys.scene.goal_check import NO_GOAL, GoalTable
from imagine_phys.scene.model import color_ids_of_rgb


class ObservationOracle:
    """``all_pairs(states (B, 240), goals) -> (B, G) bool``: would the social partner say each goal of each state."""

    def __init__(self, vocabulary: Vocabulary = DEFAULT_VOCABULARY, num_objects: int = 3) -> None:
        self.vocabulary, self.num_objects = vocabulary, num_objects
        self.table = GoalTable(vocabulary)
        self._rows: dict[str, int] = {}

    def rows(self, goals: Sequence[str]) -> np.ndarray:
        """Goal-table rows; ``NO_GOAL`` (never satisfied) for strings the grammar rejects."""
        out = np.empty(len(goals), dtype=np.int64)
        for i, goal in enumerate(goals):
            row = self._rows.get(goal)
            if row is None:
                try:
                    row = self.table.row(goal)
                except GoalError:
                    row = NO_GOAL
                self._rows[goal] = row
            out[i] = row
        return out

    def all_pairs(self, states: np.ndarray, goals: Sequence[str]) -> np.ndarray:
        """(B, G) bool for every (state, goal) pair."""
        states = np.asarray(states, dtype=np.float32)
        b, k = states.shape[0], self.num_objects
        half = frame_size(k, len(self.vocabulary.types_sorted))
        width = (half - BODY_SIZE) // k
        objects = states[:, BODY_SIZE:half].reshape(b, k, width)
        deltas = states[:, half + BODY_SIZE:].reshape(b, k, width)
        type_id = objects[..., TYPE_SLICE].argmax(axis=-1)
        color_id = color_ids_of_rgb(objects[..., RGB_SLICE].reshape(-1, 3), self.vocabulary).reshape(b, k)
        tc = type_id * len(self.vocabulary.colors) + color_id  # (B, K)
        held = objects[..., HELD_INDEX] > 0
        grown = deltas[..., SIZE_INDEX] > GROWTH_EPSILON
        t = self.table
        rows = self.rows(goals)
        match = t.tc_mask[rows][:, tc]  # (G, B, K)
        grasp = (match & held[None] & t.is_grasp[rows, None, None]).any(axis=-1)
        grow = (match & grown[None] & t.is_grow[rows, None, None]).any(axis=-1)
        agent = states[:, None, :2].astype(np.float64)  # (B, 1, 2)
        go = ((agent > t.low[rows][None]) & (agent < t.high[rows][None])).all(axis=-1)  # (B, G)
        return (grasp | grow).T | go

    def paired(self, states: np.ndarray, goals: Sequence[str]) -> np.ndarray:
        """(B,) bool: state b against goal b."""
        names = np.asarray(goals, dtype=object)
        distinct, inverse = np.unique(names, return_inverse=True)
        table = self.all_pairs(states, list(distinct))
        return table[np.arange(len(names)), inverse.reshape(-1)]
