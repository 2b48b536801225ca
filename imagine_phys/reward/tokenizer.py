"""Goal strings → one-hot token tensors for the language encoder (docs/agent.md, Language encoder).

Vocabulary: the 50 lowercase words of the goal grammar, sorted, shifted by one so that index 0 is padding
(51 entries). A goal becomes ``(max_len, 51)``: one one-hot row per word, then zero rows (padding never sets
column 0, so a padded step is an all-zero input).

Unknown words. ``unknown="error"`` (the default) raises a ``ValueError`` naming the word and the vocabulary, so a
typo or a word from another vocabulary is never silently encoded. ``unknown="zero"`` encodes each unseen word as an
all-zero row (indistinguishable from padding at that step; the sentence length is unchanged). Note that the
paper's Type 2 generalization does not need it: ``flower`` is in the vocabulary (it occurs in G_test), it is just
never *trained* on, so its one-hot input weights keep their initial values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
import torch

from grammar.vocabulary import DEFAULT_VOCABULARY

UnknownPolicy = Literal["error", "zero"]
PAD_ID = 0
#: Token id used internally for an unknown word under ``unknown="zero"`` (never a one-hot column).
UNKNOWN_ID = -1


def split_goal(goal: str) -> list[str]:
    """Lowercase word tokens of a goal string (``"Go top left"`` → ``["go", "top", "left"]``)."""
    return goal.lower().split()


@dataclass(frozen=True)
class Tokenizer:
    """Maps goal strings to padded token ids and one-hot tensors."""

    words: tuple[str, ...] = DEFAULT_VOCABULARY.words
    """Vocabulary words (lowercase); word ``words[k]`` gets token id ``k + 1``."""
    max_len: int = 4
    """Longest goal in words; shorter goals are right-padded."""
    _id_cache: dict[tuple[str, UnknownPolicy], tuple[int, ...]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @cached_property
    def word_to_id(self) -> dict[str, int]:
        """Token id of each vocabulary word (1-based; 0 is padding)."""
        return {w: k + 1 for k, w in enumerate(self.words)}

    @property
    def size(self) -> int:
        """Number of token ids including padding (51 for the default vocabulary)."""
        return len(self.words) + 1

    def goal_ids(self, goal: str, unknown: UnknownPolicy = "error") -> tuple[int, ...]:
        """Padded token ids of one goal; ``UNKNOWN_ID`` marks an unseen word under ``unknown="zero"``."""
        key = (goal, unknown)
        cached = self._id_cache.get(key)
        if cached is not None:
            return cached
        if unknown not in ("error", "zero"):
            raise ValueError(f"unknown must be 'error' or 'zero', got {unknown!r}")
        tokens = split_goal(goal)
        if not tokens:
            raise ValueError(f"empty goal string {goal!r}")
        if len(tokens) > self.max_len:
            raise ValueError(f"goal {goal!r} has {len(tokens)} words; the tokenizer's max_len is {self.max_len}")
        ids = []
        for word in tokens:
            token = self.word_to_id.get(word)
            if token is None:
                if unknown == "error":
                    raise ValueError(
                        f"word {word!r} of goal {goal!r} is not in the vocabulary {list(self.words)}; "
                        "pass unknown='zero' to encode unseen words as all-zero inputs"
                    )
                token = UNKNOWN_ID
            ids.append(token)
        result = tuple(ids) + (PAD_ID,) * (self.max_len - len(ids))
        self._id_cache[key] = result
        return result

    def ids(self, goals: Sequence[str], unknown: UnknownPolicy = "error") -> np.ndarray:
        """(G, max_len) int64 token ids of a batch of goals."""
        out = np.empty((len(goals), self.max_len), dtype=np.int64)
        for row, goal in enumerate(goals):
            out[row] = self.goal_ids(goal, unknown)
        return out

    def encode(
        self, goals: Sequence[str], unknown: UnknownPolicy = "error", device: torch.device | str | None = None
    ) -> torch.Tensor:
        """(G, max_len, size) float32 one-hot encoding; padding and unknown words are all-zero rows."""
        ids = torch.from_numpy(self.ids(goals, unknown))
        onehot = torch.zeros(len(goals), self.max_len, self.size, dtype=torch.float32)
        valid = ids > PAD_ID
        rows, cols = valid.nonzero(as_tuple=True)
        onehot[rows, cols, ids[valid]] = 1.0
        return onehot if device is None else onehot.to(device)
