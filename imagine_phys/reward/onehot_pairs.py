"""MAR's all-pairs first layer with the type one-hot read as a table lookup (docs/agent.md, Reward function).

A MAR sub-state ``[body, Δbody, obj, Δobj]`` (84 columns) spends 64 of them on the object's type: a one-hot (32)
and its change since the first frame, which is zero (an object never changes type). Against a gate-folded weight
``W' = W diag α_g`` those 64 columns contribute exactly one column of ``W'``, so the first layer of every
(object, goal) pair is a 20-column matmul plus one row of a per-type table that also holds the bias: about 4× fewer
multiplications than the 84-column matmul. The no-grad all-pairs calls (HER relabelling, the judgement cache,
validation) take this path when every input row has that form, which every env state has; other inputs take the
plain matmul. Probabilities equal the plain path's up to float rounding (the same products, summed in another order).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from imagine_phys.envs.observation import BODY_SIZE, OBJECT_SIZE, TYPE_SLICE
from imagine_phys.envs.state_layout import index_on_device

#: Sub-state columns of the object's type one-hot and of its delta to the first frame.
_OBJECT_START, _DELTA_OBJECT_START = 2 * BODY_SIZE, 2 * BODY_SIZE + OBJECT_SIZE
TYPE_COLUMNS = np.arange(_OBJECT_START + TYPE_SLICE.start, _OBJECT_START + TYPE_SLICE.stop)
DELTA_TYPE_COLUMNS = np.arange(_DELTA_OBJECT_START + TYPE_SLICE.start, _DELTA_OBJECT_START + TYPE_SLICE.stop)
#: The other 20 columns (body, its delta, the object's position, size, colour, held flag and their deltas).
DENSE_COLUMNS = np.setdiff1d(np.arange(2 * (BODY_SIZE + OBJECT_SIZE)), np.concatenate([TYPE_COLUMNS,
                                                                                        DELTA_TYPE_COLUMNS]))
for _columns in (TYPE_COLUMNS, DELTA_TYPE_COLUMNS, DENSE_COLUMNS):
    _columns.setflags(write=False)


class TypeLookupGates(NamedTuple):
    """Gate-folded first-layer weights split for the type lookup (:func:`split_folded`)."""

    dense: torch.Tensor
    """(G, H, 20): each goal's folded weight on :data:`DENSE_COLUMNS`."""
    types: torch.Tensor
    """(T, G, H): the folded weight's column of type t, plus the layer's bias, for each goal."""


def split_folded(folded: torch.Tensor, bias: torch.Tensor) -> TypeLookupGates:
    """(G, H, 84) gate-folded weights (``fold_goal_gates``) and the layer's (H,) bias → the lookup form."""
    dense = folded.index_select(2, index_on_device(DENSE_COLUMNS, folded.device))
    types = folded.index_select(2, index_on_device(TYPE_COLUMNS, folded.device)).permute(2, 0, 1) + bias
    return TypeLookupGates(dense, types.contiguous())


def select_goals(gates: TypeLookupGates, rows: torch.Tensor | slice) -> TypeLookupGates:
    """The gates of some goals: ``rows`` indexes (or slices) the goal axis of both tables."""
    if isinstance(rows, slice):
        return TypeLookupGates(gates.dense[rows], gates.types[:, rows])
    return TypeLookupGates(gates.dense.index_select(0, rows), gates.types.index_select(1, rows))


def object_types(substates: torch.Tensor) -> torch.Tensor | None:
    """(N,) type index of each (N, 84) sub-state row, or None unless every row's type block is one-hot (exactly one
    1, the rest 0) and its delta is all zero: the inputs on which the lookup is exact."""
    onehot = substates.index_select(1, index_on_device(TYPE_COLUMNS, substates.device))
    delta = substates.index_select(1, index_on_device(DELTA_TYPE_COLUMNS, substates.device))
    exact = ((onehot == 0) | (onehot == 1)).all() & (onehot.sum(1) == 1).all() & (delta == 0).all()
    return onehot.argmax(1) if bool(exact) else None


def lookup_pair_logits(
    substates: torch.Tensor, types: torch.Tensor, gates: TypeLookupGates, second: nn.Linear, block_elements: int,
    max_elements: int,
) -> torch.Tensor:
    """(N, 84) sub-states with their (N,) ``types`` × G goals → (N, G) logits of ``second(relu(first(x ⊙ α_g)))``.

    Goals go in blocks whose weights hold about ``block_elements`` floats and inputs in chunks of at most
    ``max_elements`` hidden activations, written into one buffer per call (a fresh 2 MB tensor per chunk would be
    a fresh mapping of memory, faulted in page by page)."""
    goals, hidden = gates.dense.shape[0], gates.dense.shape[1]
    logits = torch.empty(substates.shape[0], goals, dtype=torch.float32, device=substates.device)
    if goals == 0 or substates.shape[0] == 0:
        return logits
    dense_x = substates.index_select(1, index_on_device(DENSE_COLUMNS, substates.device))
    out_w = second.weight.reshape(hidden)
    block = max(1, min(goals, block_elements // (hidden * dense_x.shape[1])))
    rows = max(1, min(substates.shape[0], max_elements // (block * hidden)))
    buffer = torch.empty(rows * block * hidden, dtype=torch.float32, device=substates.device)
    for g0 in range(0, goals, block):
        g1 = min(goals, g0 + block)
        width = (g1 - g0) * hidden
        weight = gates.dense[g0:g1].reshape(width, dense_x.shape[1])
        table = gates.types[:, g0:g1].reshape(gates.types.shape[0], width)
        for start in range(0, substates.shape[0], rows):
            stop = min(substates.shape[0], start + rows)
            pre = buffer[: (stop - start) * width].view(stop - start, width)
            torch.index_select(table, 0, types[start:stop], out=pre)
            pre.addmm_(dense_x[start:stop], weight.T).relu_()
            logits[start:stop, g0:g1] = torch.matmul(pre.view(stop - start, g1 - g0, hidden), out_w)
    return logits.add_(second.bias)


__all__ = ["DENSE_COLUMNS", "TypeLookupGates", "lookup_pair_logits", "object_types", "select_goals", "split_folded"]
