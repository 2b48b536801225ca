"""Reward heads (MAR, FAR) and the :class:`RewardModel` that bundles tokenizer, encoder, head and OR
(docs/agent.md, Reward function).

Every head offers two batched calls on raw states (B, 240):

* paired — ``forward(states, h)`` with one goal embedding per state, (B, 100) → :class:`RewardOutput`;
* all pairs — ``all_pairs(states, h)`` with G goal embeddings, (G, 100) → (B, G) probabilities, the HER relabelling
  call. The attention gate is folded into the first layer's weights, ``(x ⊙ α_g) Wᵀ = x (W diag α_g)ᵀ``, so one
  (B·K, 84) × (84, G·100) matmul replaces materialising the gated inputs for every pair; states are split in chunks
  so that the hidden activations never exceed ``max_chunk_elements``. Under bfloat16 autocast (no grad) the first
  layer and its ReLU run as one fused oneDNN kernel when available (see :mod:`imagine_phys.reward.fused`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from imagine_phys.envs.state_layout import NUM_OBJECTS, STATE_DIM, SUBSTATE_DIM, object_substates
from imagine_phys.reward.encoder import EMBEDDING_DIM, EmbeddingCache, EncoderKind, LanguageEncoder
from imagine_phys.reward.fused import linear_relu
from imagine_phys.reward.onehot_pairs import TypeLookupGates, lookup_pair_logits, object_types, split_folded
from imagine_phys.reward.or_net import OrKind, OrNetRecipe, make_or
from imagine_phys.reward.tokenizer import Tokenizer, UnknownPolicy


class RewardArchitecture(str, Enum):
    """Architecture of the learned reward (``str``-valued: configs and JSON keep ``"mar"``/``"far"``)."""

    MAR = "mar"
    """Modular attention: one shared network per object, combined by an OR (the default)."""
    FAR = "far"
    """Flat attention: one network over the whole state (the comparison)."""

    def __str__(self) -> str:
        return self.value


#: Default cap on hidden activations held at once by an all-pairs call (floats): 32 MB in float32.
MAX_CHUNK_ELEMENTS = 1 << 23
#: Gate-folded first-layer weights multiplied at once by an all-pairs call (floats): 2 MB in float32, which stays
#: in a core's cache across a chunk of inputs (62 goals for MAR, 21 for FAR).
FOLDED_BLOCK_ELEMENTS = 1 << 19


class RewardOutput(NamedTuple):
    """Result of a paired call: the reward probability and what explains it."""

    prob: torch.Tensor
    """(N,) probability that the goal is reached."""
    object_probs: torch.Tensor | None
    """(N, K) per-object probabilities r_i (MAR only)."""
    attention: torch.Tensor
    """(N, 84) for MAR, (N, 240) for FAR: the goal's attention vector."""


def binary_reward(prob: torch.Tensor, threshold: float = 0.5) -> torch.Tensor:
    """Binary reward (docs/agent.md, Binary reward): 0 where ``prob > threshold`` else −1 (float32)."""
    return torch.where(prob > threshold, 0.0, -1.0).to(torch.float32)


def _fold_gates(alpha: torch.Tensor, first: nn.Linear) -> tuple[torch.Tensor, torch.Tensor]:
    """``first``'s weight with each gate folded in, (G·H, D), and its bias repeated per gate, (G·H,)."""
    return _flat_folded(fold_goal_gates(alpha, first), first)


def fold_goal_gates(alpha: torch.Tensor, first: nn.Linear) -> torch.Tensor:
    """(G, H, D): ``first``'s weight with goal g's gate folded in, ``W diag α_g``, for each goal."""
    return alpha[:, None, :] * first.weight[None]


_Fold = tuple[tuple[torch.Tensor, torch.Tensor], TypeLookupGates | None]


class _FoldedGates:
    """The last gate-folded weights of a head, reused while the goals' embeddings and the weights are unchanged.

    Folding costs G × H × D multiplications per all-pairs call (2.5M for 295 goals), as much as scoring a few
    hundred pairs; the judgement cache asks for the same goals on every fill, between calls on other goals, so the
    last ``size`` goal sets are kept. Only without autograd.
    """

    def __init__(self, size: int = 2) -> None:
        self.size = size
        self._entries: list[tuple[tuple[object, ...], torch.Tensor, _Fold]] = []

    def get(self, h: torch.Tensor, head: nn.Module, fold: Callable[[], _Fold]) -> _Fold:
        if torch.is_grad_enabled():
            return fold()
        key = (h.shape, h.dtype, h.device, torch.is_autocast_enabled(h.device.type),
               *((p.data_ptr(), p._version) for p in head.parameters()))
        for index, (entry_key, embeddings, folded) in enumerate(self._entries):
            if entry_key == key and torch.equal(embeddings, h):
                self._entries.insert(0, self._entries.pop(index))  # most recently used first
                return folded
        folded = fold()
        self._entries = [(key, h.detach().clone(), folded), *self._entries[: self.size - 1]]
        return folded


def _gated_hidden_logits(
    inputs: torch.Tensor, folded: tuple[torch.Tensor, torch.Tensor], first: nn.Linear, second: nn.Linear,
    max_elements: int,
) -> torch.Tensor:
    """(N, D) inputs × G gates → (N, G) logits of ``second(relu(first(x ⊙ α_g)))`` for every pair, from the gates
    folded into ``first`` (``_fold_gates``: (G·H, D) weight, (G·H,) bias).

    Goals are taken in blocks whose folded weights fit a core's cache (:data:`FOLDED_BLOCK_ELEMENTS`), and inputs in
    chunks whose hidden activations stay under ``max_elements``: with every goal at once the (G·H, D) weight is
    streamed from memory for each chunk (1.5× slower per pair at 311 goals). The blocks change no value: each logit is
    the same dot products in the same order."""
    hidden = first.out_features
    weight, bias = folded
    goals = weight.shape[0] // hidden
    if goals == 0 or inputs.shape[0] == 0:
        return inputs.new_zeros(inputs.shape[0], goals, dtype=torch.float32)
    out_w = second.weight.reshape(hidden)
    block = max(1, min(goals, FOLDED_BLOCK_ELEMENTS // (hidden * first.in_features)))
    rows = max(1, max_elements // (block * hidden))
    logits = torch.empty(inputs.shape[0], goals, dtype=torch.float32, device=inputs.device)
    # Plain float32 without autograd: every chunk's activations go into one buffer (a fresh 2 MB tensor per chunk
    # is a fresh mapping of memory, faulted in page by page).
    reuse = not torch.is_grad_enabled() and not torch.is_autocast_enabled(inputs.device.type)
    buffer = inputs.new_empty(min(rows, inputs.shape[0]) * block * hidden) if reuse else None
    for g0 in range(0, goals, block):
        g1 = min(goals, g0 + block)
        block_weight, block_bias = weight[g0 * hidden : g1 * hidden], bias[g0 * hidden : g1 * hidden]
        for start in range(0, inputs.shape[0], rows):
            chunk = inputs[start : start + rows]
            if buffer is None:
                pre = linear_relu(chunk, block_weight, block_bias)
            else:
                pre = buffer[: len(chunk) * (g1 - g0) * hidden].view(len(chunk), (g1 - g0) * hidden)
                torch.addmm(block_bias, chunk, block_weight.T, out=pre).relu_()
            pre = pre.view(-1, g1 - g0, hidden)
            logits[start : start + rows, g0:g1] = torch.matmul(pre, out_w.to(pre.dtype)).float()
    return logits + second.bias


def _flat_folded(folded: torch.Tensor, first: nn.Linear) -> tuple[torch.Tensor, torch.Tensor]:
    """(G, H, D) folded gates (:func:`fold_goal_gates`) as the (G·H, D) weight and (G·H,) bias of one matmul."""
    goals = folded.shape[0]
    return folded.reshape(goals * first.out_features, first.in_features), first.bias.repeat(goals)


class MARHead(nn.Module):
    """Modular-attention reward: gated per-object sub-states, shared per-object MLP, OR over objects."""

    def __init__(self, or_module: nn.Module, embed: int = EMBEDDING_DIM, hidden: int = 100) -> None:
        super().__init__()
        self.attention = nn.Linear(embed, SUBSTATE_DIM)
        self.hidden = nn.Linear(SUBSTATE_DIM, hidden)
        self.out = nn.Linear(hidden, 1)
        self.or_module = or_module
        self._folded = _FoldedGates()

    def forward(self, states: torch.Tensor, h: torch.Tensor) -> RewardOutput:
        """Paired call: (N, 240) states, (N, embed) goal embeddings."""
        alpha = torch.sigmoid(self.attention(h))
        x = object_substates(states) * alpha[:, None, :]
        r = torch.sigmoid(self.out(torch.relu(self.hidden(x)))).squeeze(-1)  # (N, K)
        return RewardOutput(self.or_module(r), r, alpha)

    def all_pairs(
        self, states: torch.Tensor, h: torch.Tensor, max_chunk_elements: int = MAX_CHUNK_ELEMENTS
    ) -> torch.Tensor:
        """(B, 240) states × (G, embed) embeddings → (B, G) probabilities."""
        alpha = torch.sigmoid(self.attention(h))
        folded, lookup = self._folded.get(h, self, lambda: self._fold(alpha))
        return self._all_pairs(states, lambda: folded, lookup, max_chunk_elements)

    def _fold(self, alpha: torch.Tensor) -> _Fold:
        """The flat folded gates and, without autograd, their type-lookup form."""
        folded = fold_goal_gates(alpha, self.hidden)
        lookup = None if torch.is_grad_enabled() else split_folded(folded, self.hidden.bias)
        return _flat_folded(folded, self.hidden), lookup

    def fold_goals(self, h: torch.Tensor) -> torch.Tensor:
        """(G, H, 84): each goal's gate folded into the per-object layer, for :meth:`all_pairs_folded`."""
        return fold_goal_gates(torch.sigmoid(self.attention(h)), self.hidden)

    def split_goals(self, folded: torch.Tensor) -> TypeLookupGates:
        """The type-lookup form of :meth:`fold_goals`' output (:mod:`imagine_phys.reward.onehot_pairs`)."""
        return split_folded(folded, self.hidden.bias)

    def all_pairs_folded(
        self, states: torch.Tensor, folded: torch.Tensor | Callable[[], torch.Tensor],
        max_chunk_elements: int = MAX_CHUNK_ELEMENTS, lookup: TypeLookupGates | None = None,
    ) -> torch.Tensor:
        """(B, 240) states × (G, H, 84) folded gates (:meth:`fold_goals`) → (B, G) probabilities.

        With ``lookup`` (:meth:`split_goals` of the same gates), env states are scored by the type lookup and
        ``folded`` may be a function that makes the gates only if the plain path needs them."""
        return self._all_pairs(states, lambda: _flat_folded(folded() if callable(folded) else folded, self.hidden),
                               lookup, max_chunk_elements)

    def _all_pairs(
        self, states: torch.Tensor, folded: Callable[[], tuple[torch.Tensor, torch.Tensor]],
        lookup: TypeLookupGates | None, max_chunk_elements: int,
    ) -> torch.Tensor:
        batch = states.shape[0]
        sub = object_substates(states).reshape(batch * NUM_OBJECTS, SUBSTATE_DIM)
        types = None
        if lookup is not None and not torch.is_grad_enabled() and not torch.is_autocast_enabled(states.device.type):
            types = object_types(sub)
        if types is not None and lookup is not None:
            logits = lookup_pair_logits(sub, types, lookup, self.out, FOLDED_BLOCK_ELEMENTS, max_chunk_elements)
        else:
            logits = _gated_hidden_logits(sub, folded(), self.hidden, self.out, max_chunk_elements)
        r = torch.sigmoid(logits).view(batch, NUM_OBJECTS, logits.shape[1]).transpose(1, 2)
        with torch.autocast(states.device.type, enabled=False):  # the OR is tiny: keep it in float32
            return self.or_module(r)


class FARHead(nn.Module):
    """Flat-attention reward: one attention vector over the whole state, then an MLP with one hidden layer."""

    def __init__(self, embed: int = EMBEDDING_DIM, hidden: int = 100) -> None:
        super().__init__()
        self.attention = nn.Linear(embed, STATE_DIM)
        self.hidden = nn.Linear(STATE_DIM, hidden)
        self.out = nn.Linear(hidden, 1)

    def forward(self, states: torch.Tensor, h: torch.Tensor) -> RewardOutput:
        """Paired call: (N, 240) states, (N, embed) goal embeddings."""
        alpha = torch.sigmoid(self.attention(h))
        prob = torch.sigmoid(self.out(torch.relu(self.hidden(states * alpha)))).squeeze(-1)
        return RewardOutput(prob, None, alpha)

    def all_pairs(
        self, states: torch.Tensor, h: torch.Tensor, max_chunk_elements: int = MAX_CHUNK_ELEMENTS
    ) -> torch.Tensor:
        """(B, 240) states × (G, embed) embeddings → (B, G) probabilities."""
        alpha = torch.sigmoid(self.attention(h))
        return torch.sigmoid(_gated_hidden_logits(states, _fold_gates(alpha, self.hidden), self.hidden, self.out,
                                                  max_chunk_elements))

    def fold_goals(self, h: torch.Tensor) -> torch.Tensor:
        """(G, H, 240): each goal's gate folded into the hidden layer, for :meth:`all_pairs_folded`."""
        return fold_goal_gates(torch.sigmoid(self.attention(h)), self.hidden)

    def all_pairs_folded(
        self, states: torch.Tensor, folded: torch.Tensor, max_chunk_elements: int = MAX_CHUNK_ELEMENTS
    ) -> torch.Tensor:
        """(B, 240) states × (G, H, 240) folded gates (:meth:`fold_goals`) → (B, G) probabilities."""
        return torch.sigmoid(_gated_hidden_logits(states, _flat_folded(folded, self.hidden), self.hidden, self.out,
                                                  max_chunk_elements))


@dataclass(frozen=True)
class RewardModelConfig:
    """Architecture of the learned reward function."""

    architecture: RewardArchitecture = RewardArchitecture.MAR
    """``"mar"`` (modular attention, the default) or ``"far"`` (flat attention, the comparison)."""
    hidden: int = 100
    """Hidden units of the reward MLP."""
    embed: int = EMBEDDING_DIM
    """LSTM hidden units = goal-embedding size."""
    encoder: EncoderKind = "lstm"
    """The goal encoder: ``"lstm"`` (the original's) or ``"bag"``, a labelled variant whose embedding is the sum of
    learned word vectors (composition by construction; see :class:`~imagine_phys.reward.encoder.LanguageEncoder`)."""
    or_kind: OrKind = "net"
    """OR over objects (MAR only): ``"net"`` (frozen soft-OR), ``"max"`` or ``"noisy_or"``."""
    or_net: OrNetRecipe = "soft"
    """How the OR net is trained: ``"soft"`` (the original's recipe, the default) or ``"sharp"`` (a step at 0.5, on
    which reward training stalls for some seeds; runs stored before this field used it): see
    :mod:`imagine_phys.reward.or_net`."""
    or_path: str | None = None
    """Where the soft-OR weights are cached; None = ``~/.cache/imagine_phys/or_net_<hash>.pt``."""
    unknown: UnknownPolicy = "error"
    """Unseen words in goals: ``"error"`` or ``"zero"`` (all-zero input); see the tokenizer."""
    bf16: bool = False
    """Run the no-grad all-pairs calls (``prob_pairs``/``judge_pairs``) under bfloat16 autocast."""
    max_chunk_elements: int = MAX_CHUNK_ELEMENTS
    """Cap on hidden activations held at once by an all-pairs call."""
    seed: int = 0
    """Seed of the weight initialisation."""


def as_states(states: torch.Tensor | np.ndarray, device: torch.device) -> torch.Tensor:
    """A (B, 240) float32 tensor on ``device`` (zero-copy for float32 numpy on CPU)."""
    tensor = torch.as_tensor(states, dtype=torch.float32, device=device)
    if tensor.ndim != 2 or tensor.shape[1] != STATE_DIM:
        raise ValueError(f"states must have shape (B, {STATE_DIM}), got {tuple(tensor.shape)}")
    return tensor


class RewardModel(nn.Module):
    """Learned reward: goal strings → LSTM embeddings → reward head (MAR or FAR) → probability of success."""

    def __init__(
        self,
        config: RewardModelConfig = RewardModelConfig(),
        *,
        or_module: nn.Module | None = None,
        tokenizer: Tokenizer | None = None,
    ) -> None:
        super().__init__()
        self.config = config
        self.tokenizer = tokenizer or Tokenizer()
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(config.seed)
            self.encoder = LanguageEncoder(self.tokenizer.size, config.embed, config.encoder)
            if config.architecture == RewardArchitecture.MAR:
                or_module = or_module if or_module is not None else make_or(config.or_kind, config.or_path,
                                                                          recipe=config.or_net)
                self.head: MARHead | FARHead = MARHead(or_module, config.embed, config.hidden)
            elif config.architecture == RewardArchitecture.FAR:
                self.head = FARHead(config.embed, config.hidden)
            else:
                expected = " or ".join(repr(a.value) for a in RewardArchitecture)
                raise ValueError(f"unknown architecture {config.architecture!r}; expected {expected}")
        self.cache = EmbeddingCache(self.encoder, self.tokenizer, config.unknown)

    @property
    def device(self) -> torch.device:
        return next(self.encoder.parameters()).device

    def trainable_parameters(self) -> list[nn.Parameter]:
        """Encoder and head parameters, without the frozen OR net."""
        return [p for p in self.parameters() if p.requires_grad]

    def mark_updated(self) -> None:
        """Tell embedding caches the weights changed (optimizer steps are also detected automatically)."""
        self.encoder.bump_version()

    def encode(self, goals: Sequence[str]) -> torch.Tensor:
        """(G, embed) goal embeddings, cached and without gradient (for the policy and relabelling)."""
        return self.cache.get(goals)

    def encode_with_grad(self, goals: Sequence[str]) -> torch.Tensor:
        """(G, embed) goal embeddings through the encoder with gradients (for training)."""
        return self.encoder(self.tokenizer.encode(goals, self.config.unknown, device=self.device))

    def explain(self, states: torch.Tensor | np.ndarray, goal_emb: torch.Tensor) -> RewardOutput:
        """Paired call with per-object probabilities (MAR) and attention vectors, for visualisation."""
        states = as_states(states, self.device)
        if goal_emb.shape[0] != states.shape[0]:
            raise ValueError(f"paired call needs one embedding per state: {goal_emb.shape[0]} vs {states.shape[0]}")
        return self.head(states, goal_emb)

    def prob(self, states: torch.Tensor | np.ndarray, goal_emb: torch.Tensor) -> torch.Tensor:
        """Paired call: (B, 240) states with (B, embed) embeddings → (B,) probabilities."""
        return self.explain(states, goal_emb).prob

    def prob_all(self, states: torch.Tensor | np.ndarray, goal_emb: torch.Tensor) -> torch.Tensor:
        """All pairs: (B, 240) states × (G, embed) embeddings → (B, G) probabilities (differentiable)."""
        return self.head.all_pairs(as_states(states, self.device), goal_emb, self.config.max_chunk_elements)

    def prob_pairs(
        self, states: torch.Tensor | np.ndarray, goals: Sequence[str], *, bf16: bool | None = None
    ) -> torch.Tensor:
        """All pairs by goal strings, no gradient, cached embeddings: (B, G) float32 probabilities."""
        use_bf16 = self.config.bf16 if bf16 is None else bf16
        context = torch.autocast(self.device.type, dtype=torch.bfloat16) if use_bf16 else nullcontext()
        with torch.no_grad(), context:
            return self.prob_all(states, self.encode(goals)).float()

    def judge_pairs(
        self, states: torch.Tensor | np.ndarray, goals: Sequence[str], *, bf16: bool | None = None
    ) -> torch.Tensor:
        """(B, G) bool: whether each state reaches each goal (probability > 0.5), in one batched call."""
        return self.prob_pairs(states, goals, bf16=bf16) > 0.5
