"""All-pairs reward calls by goal strings that do each goal's work once per version of the weights
(docs/agent.md, Judgement cache).

The judgement cache asks the reward, between two reward updates, for hundreds of small all-pairs calls on changing
subsets of the same few hundred goals (50 candidates of one group of transitions, or every goal). Per call, looking up
the embeddings, computing the attention gates and folding them into the first layer costs as much as scoring a few
dozen states. A :class:`GoalJudge` keeps every goal's folded gates in one table and slices or gathers them per call;
it recomputes the table whenever any weight of the model changes (optimizer steps, ``load_state_dict``, an explicit
:meth:`RewardModel.mark_updated`), so it is never stale. Its matmuls hold at most :data:`CHUNK_ELEMENTS` hidden
activations, which keeps them in cache (the measured effect is in docs/agent.md). For MAR it also keeps the gates'
type-lookup form (:mod:`imagine_phys.reward.onehot_pairs`), which scores env states with about 4× fewer
multiplications. Probabilities equal ``prob_all``'s up to float rounding (the gates of a subset come from another
batch of the same matmul).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from imagine_phys.reward.models import MARHead, RewardModel
from imagine_phys.reward.onehot_pairs import TypeLookupGates, select_goals

#: Hidden activations per matmul (floats, 2 MB): small enough to stay in a core's cache between the matmul that
#: writes them and the ReLU and output layer that read them (bought rows are judged on hundreds of goals at once).
CHUNK_ELEMENTS = 1 << 19


class GoalJudge:
    """``judge(states, goals)`` → (B, G) reward probabilities, as ``model.prob_all(states, model.encode(goals))``."""

    def __init__(self, model: RewardModel) -> None:
        self.model = model
        self._parameters = list(model.parameters())
        self._key: tuple[object, ...] | None = None
        self._row: dict[str, int] = {}
        self._goals: list[str] = []
        self._table = torch.empty(0)  # (capacity, H, D): rows [0, len(_goals)) are folded gates
        self._lookup: TypeLookupGates | None = None  # MAR: the same rows in type-lookup form
        self.folds = 0
        """Goals folded since the judge was made (a goal is folded again after every change of the weights)."""

    def __call__(self, states: torch.Tensor, goals: Sequence[str]) -> torch.Tensor:
        """(B, G) probabilities that each state reaches each goal; no gradient."""
        with torch.no_grad():
            self._refresh()
            missing = list(dict.fromkeys(g for g in goals if g not in self._row))
            if missing:
                self._append(missing)
            rows = np.fromiter((self._row[g] for g in goals), dtype=np.int64, count=len(goals))
            picked: slice | torch.Tensor
            if rows.size and (np.diff(rows) == 1).all():
                picked = slice(int(rows[0]), int(rows[-1]) + 1)  # consecutive rows (every goal): no copy
            else:
                picked = torch.from_numpy(rows).to(self._table.device)

            def folded() -> torch.Tensor:
                return self._table[picked] if isinstance(picked, slice) else self._table.index_select(0, picked)

            chunk = min(self.model.config.max_chunk_elements, CHUNK_ELEMENTS)
            head = self.model.head
            if isinstance(head, MARHead) and self._lookup is not None:
                return head.all_pairs_folded(states, folded, chunk, lookup=select_goals(self._lookup, picked))
            return head.all_pairs_folded(states, folded(), chunk)

    def _refresh(self) -> None:
        """Fold every known goal again if any weight (or the autocast state) changed since the table was made."""
        device = self.model.device
        key = (self.model.encoder.version, torch.is_autocast_enabled(device.type),
               *((p._version, p.data_ptr()) for p in self._parameters))
        if key == self._key:
            return
        self._key = key
        goals, self._goals, self._row = self._goals, [], {}
        self._table = torch.empty(0, device=device)
        self._lookup = None
        if goals:
            self._append(goals)

    def _append(self, goals: list[str]) -> None:
        """Fold ``goals`` (not in the table yet) into new rows; the table grows by doubling."""
        head = self.model.head
        folded = head.fold_goals(self.model.encode(goals))
        start, needed = len(self._goals), len(self._goals) + len(goals)
        capacity = max(needed, 2 * self._table.shape[0], 64) if needed > self._table.shape[0] else None
        self._table = _grown(self._table, folded, start, 0, capacity)
        if isinstance(head, MARHead):
            split = head.split_goals(folded)
            old = self._lookup or TypeLookupGates(split.dense[:0], split.types[:, :0])
            self._lookup = TypeLookupGates(_grown(old.dense, split.dense, start, 0, capacity),
                                           _grown(old.types, split.types, start, 1, capacity))
        self._row.update({g: start + k for k, g in enumerate(goals)})
        self._goals.extend(goals)
        self.folds += len(goals)


def _grown(table: torch.Tensor, rows: torch.Tensor, start: int, axis: int, capacity: int | None) -> torch.Tensor:
    """``table`` with ``rows`` written from ``start`` on its goal ``axis``, moved first into a new table of
    ``capacity`` goals (the used part copied) when one is given."""
    if capacity is not None:
        shape = list(rows.shape)
        shape[axis] = capacity
        grown = rows.new_empty(shape)
        if start:
            grown.narrow(axis, 0, start).copy_(table.narrow(axis, 0, start))
        table = grown
    table.narrow(axis, start, rows.shape[axis]).copy_(rows)
    return table


__all__ = ["GoalJudge"]
