"""LSTM language encoder and a cache of goal embeddings that follows the encoder's weights
(docs/agent.md, Language encoder).

The encoder runs all ``max_len`` steps (padding included) and returns the output of the last step, as the original
does. The same encoder gives goal embeddings to the policy; those are read through :class:`EmbeddingCache`
without gradients.

Cache invalidation: the cache is keyed on :meth:`LanguageEncoder.weights_key`, which combines an explicit
counter (:meth:`LanguageEncoder.bump_version`, called by the reward trainer after its updates) with the in-place
version counters of the parameter tensors, which every optimizer step and ``load_state_dict`` increment. Either
change empties the cache at the next lookup.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import torch
from torch import nn

from imagine_phys.reward.tokenizer import Tokenizer, UnknownPolicy

EMBEDDING_DIM = 100
EncoderKind = Literal["lstm", "bag"]
ENCODER_KINDS: tuple[EncoderKind, ...] = ("lstm", "bag")


class LanguageEncoder(nn.Module):
    """LSTM(vocab → 100); embedding = output after the last (padded) time step.

    ``kind="bag"`` is a labelled variant, not the original's: the embedding is a learned linear map of the goal's
    word counts, so a goal's embedding is the sum of its words' and word order is ignored. It exists to test whether
    composing words by construction changes what the reward generalises to (docs/results/physics_reward.md)."""

    def __init__(self, vocab_size: int = 51, hidden: int = EMBEDDING_DIM, kind: EncoderKind = "lstm") -> None:
        super().__init__()
        if kind == "lstm":
            self.lstm = nn.LSTM(vocab_size, hidden, batch_first=True)
            # The original: weights uniform in [-0.1, 0.1] (torch's default for 100 units), biases zero.
            for name, param in self.lstm.named_parameters():
                if name.startswith("bias"):
                    nn.init.zeros_(param)
        elif kind == "bag":
            self.words = nn.Linear(vocab_size, hidden, bias=False)
            nn.init.uniform_(self.words.weight, -0.1, 0.1)  # the LSTM's scale
        else:
            raise ValueError(f"encoder kind must be one of {ENCODER_KINDS}, got {kind!r}")
        self.kind = kind
        self.hidden = hidden
        self.version = 0

    def forward(self, onehot: torch.Tensor) -> torch.Tensor:
        """(G, L, vocab) one-hot goals → (G, hidden) embeddings."""
        if self.kind == "bag":
            return self.words(onehot.sum(dim=1))  # padding rows are zero, so only the words count
        out, _ = self.lstm(onehot)
        return out[:, -1]

    def bump_version(self) -> None:
        """Mark the weights as changed (explicit invalidation of every embedding cache)."""
        self.version += 1

    def weights_key(self) -> tuple[int, ...]:
        """Changes whenever the weights may have changed: explicit version + parameter version counters."""
        return (self.version, *(p._version for p in self.parameters()), *(p.data_ptr() for p in self.parameters()))


class EmbeddingCache:
    """Embeddings of goal strings computed once per encoder weights (no gradient), looked up by name."""

    def __init__(self, encoder: LanguageEncoder, tokenizer: Tokenizer, unknown: UnknownPolicy = "error") -> None:
        self.encoder = encoder
        self.tokenizer = tokenizer
        self.unknown: UnknownPolicy = unknown
        self._key: tuple[int, ...] | None = None
        self._row: dict[str, int] = {}
        self._table = torch.empty(0, encoder.hidden)
        self.misses = 0

    def clear(self) -> None:
        """Forget every cached embedding."""
        self._row = {}
        self._table = torch.empty(0, self.encoder.hidden, device=self._table.device)
        self._key = None

    def __len__(self) -> int:
        return len(self._row)

    def get(self, goals: Sequence[str]) -> torch.Tensor:
        """(G, hidden) embeddings of ``goals`` (a fresh tensor; encodes only goals not cached yet)."""
        key = self.encoder.weights_key()
        if key != self._key:
            self.clear()
            self._key = key
        missing = list(dict.fromkeys(g for g in goals if g not in self._row))
        if missing:
            self.misses += len(missing)
            device = next(self.encoder.parameters()).device
            with torch.no_grad():
                new = self.encoder(self.tokenizer.encode(missing, self.unknown, device=device))
            start = len(self._row)
            self._row.update({g: start + k for k, g in enumerate(missing)})
            self._table = torch.cat([self._table.to(new.device), new])
        index = torch.tensor([self._row[g] for g in goals], dtype=torch.long, device=self._table.device)
        return self._table.index_select(0, index)
