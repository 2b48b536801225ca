"""Batched oracle reward: is each arena's active goal satisfied by its current state, by the description rules?

Goals are encoded once per string as arrays derived from the grammar itself (``Goal.matches_object`` and
``grammar.descriptions.zones_of``), so the rules exist once: a predicate code, a zone index (Go) and a mask over
(type, color) pairs (Grasp/Grow). ``ActiveGoals.satisfied`` is then a handful of array operations per step.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from grammar.descriptions import CORNER_MARGIN, GROWTH_EPSILON, SIDE_MARGIN, zones_of
from grammar.goals import parse
from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary

NO_GOAL = -1


class ZoneMap:
    """Zones of positions as bit codes (bit i = ``vocabulary.zones[i]``), tabulated from ``zones_of``.

    Every zone boundary is one of ±SIDE_MARGIN, ±CORNER_MARGIN on an axis, so each axis splits into 9 classes (open
    intervals and the thresholds themselves); the zones of one representative point per class pair are the zones
    of the whole cell.
    """

    def __init__(self, vocabulary: Vocabulary = DEFAULT_VOCABULARY) -> None:
        self.zones = vocabulary.zones
        self.thresholds = np.array(sorted({-CORNER_MARGIN, -SIDE_MARGIN, SIDE_MARGIN, CORNER_MARGIN}))
        b = self.thresholds
        inner = [(lo + hi) / 2 for lo, hi in itertools.pairwise(b)]
        reps = [b[0] - 1.0] + [v for pair in zip(b[:-1], inner, strict=True) for v in pair] + [b[-1], b[-1] + 1.0]
        self.num_classes = len(reps)
        self.names_by_code: dict[int, tuple[str, ...]] = {}
        table = np.zeros((self.num_classes, self.num_classes), dtype=np.int64)
        for i, x in enumerate(reps):
            for j, y in enumerate(reps):
                names = zones_of(float(x), float(y))
                code = sum(1 << self.zones.index(z) for z in names)
                table[i, j] = code
                self.names_by_code[code] = names
        self.table = table.reshape(-1)
        self._stride = np.array([self.num_classes, 1], dtype=np.int64)
        self.low, self.high = self._boxes(table)

    def _boxes(self, table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each zone as an open box ``low < (x, y) < high`` (Z, 2), read off the table; checks that it is one."""
        b = np.concatenate([[-np.inf], self.thresholds, [np.inf]])
        low, high = np.zeros((len(self.zones), 2)), np.zeros((len(self.zones), 2))
        for z in range(len(self.zones)):
            cells = (table >> z) & 1 == 1
            xs, ys = np.flatnonzero(cells.any(axis=1)), np.flatnonzero(cells.any(axis=0))
            (x0, x1), (y0, y1) = (xs[0], xs[-1]), (ys[0], ys[-1])
            box = np.zeros_like(cells)
            box[x0 : x1 + 1, y0 : y1 + 1] = True
            if not np.array_equal(box, cells) or any(c % 2 for c in (x0, x1, y0, y1)):
                raise ValueError(f"zone {self.zones[z]!r} is not an open box: use ZoneMap.codes")
            low[z] = b[x0 // 2], b[y0 // 2]
            high[z] = b[x1 // 2 + 1], b[y1 // 2 + 1]
        return low, high

    def codes(self, xy: np.ndarray) -> np.ndarray:
        """Zone codes (...,) of positions (..., 2)."""
        cls = np.searchsorted(self.thresholds, xy, side="left") + np.searchsorted(self.thresholds, xy, side="right")
        return self.table[cls @ self._stride]

    def bit(self, zone: str) -> int:
        return 1 << self.zones.index(zone)


class GoalTable:
    """Goal strings encoded as rows of arrays, once each: ``predicate`` (index in ``vocabulary.predicates``),
    ``zone`` (index in ``vocabulary.zones`` or -1), the Go box ``low``/``high`` (empty otherwise) and
    ``tc_mask[row, type_id * C + color_id]`` (Grasp/Grow). The last row of every array means "no goal", so row -1
    (``NO_GOAL``) indexes it."""

    def __init__(self, vocabulary: Vocabulary = DEFAULT_VOCABULARY, zones: ZoneMap | None = None) -> None:
        self.vocabulary, self.zones = vocabulary, zones or ZoneMap(vocabulary)
        self.goals: list[str] = []
        self._rows: dict[str, int] = {}
        self._entries: list[tuple[int, int, np.ndarray]] = []
        self._pack()

    def row(self, goal: str) -> int:
        """The row of a goal string; parses it the first time (raises ``GoalError`` if the grammar rejects it)."""
        found = self._rows.get(goal)
        if found is not None:
            return found
        g, vocab = parse(goal, self.vocabulary), self.vocabulary
        mask = np.array([[g.matches_object(t, c, vocab) for c in vocab.colors] for t in vocab.types_sorted]).ravel()
        zone = vocab.zones.index(g.target) if g.predicate == "Go" else -1
        self._entries.append((vocab.predicates.index(g.predicate), zone, mask))
        self._rows[goal] = len(self.goals)
        self.goals.append(goal)
        self._pack()
        return self._rows[goal]

    def _pack(self) -> None:
        vocab = self.vocabulary
        none = (NO_GOAL, -1, np.zeros(len(vocab.types_sorted) * len(vocab.colors), dtype=bool))
        entries = [*self._entries, none]
        self.predicate = np.array([e[0] for e in entries], dtype=np.int64)
        self.zone = np.array([e[1] for e in entries], dtype=np.int64)
        self.tc_mask = np.stack([e[2] for e in entries])
        go = self.zone >= 0
        self.low = np.where(go[:, None], self.zones.low[np.maximum(self.zone, 0)], np.inf)
        self.high = np.where(go[:, None], self.zones.high[np.maximum(self.zone, 0)], -np.inf)
        self.is_grasp = self.predicate == vocab.predicates.index("Grasp")
        self.is_grow = self.predicate == vocab.predicates.index("Grow")

    def encode(self, goals: Sequence[str | None]) -> np.ndarray:
        """Rows (M,) of goal strings, ``NO_GOAL`` for ``None``."""
        return np.array([NO_GOAL if g is None else self.row(g) for g in goals], dtype=np.int64)


def any_slot(flags: np.ndarray) -> np.ndarray:
    """(N,) any over the last axis of (N, K) bools, as K - 1 ORs (numpy's reductions over a short last axis are
    ~10x slower)."""
    out = flags[:, 0].copy()
    for k in range(1, flags.shape[1]):
        out |= flags[:, k]
    return out


class ActiveGoals:
    """The goal each of N arenas pursues, as arrays ready for a per-step satisfaction test."""

    def __init__(self, table: GoalTable, num_arenas: int, num_objects: int) -> None:
        self.table = table
        n, k = num_arenas, num_objects
        self.row = np.full(n, NO_GOAL, dtype=np.int64)
        self.predicate = np.full(n, NO_GOAL, dtype=np.int64)
        self.zone = np.full(n, -1, dtype=np.int64)
        self.match = np.zeros((n, k), dtype=bool)  # which slots the goal refers to (Grasp/Grow)
        # match of Grasp arenas with a False column K+1 that flat index row * (K + 2) - 1 (held = -1) lands on
        self._grasp_match = np.zeros((n, k + 2), dtype=bool)
        self._grasp_rows = np.arange(n) * (k + 2)
        self._grow_match = np.zeros((n, k), dtype=bool)
        self._low, self._high = np.full((n, 2), np.inf), np.full((n, 2), -np.inf)  # Go boxes (empty: not Go)
        self._delta = np.zeros((n, k))
        self._grown = np.zeros((n, k), dtype=bool)
        self._none = np.zeros(n, dtype=bool)
        self._any_go = self._any_grasp = self._any_grow = False

    def set(self, ids: np.ndarray, rows: np.ndarray, type_color: np.ndarray) -> None:
        """Arenas ``ids`` (M,) now pursue goal ``rows`` (M,) in scenes whose slots have ``type_color`` ids (M, K)."""
        t, k = self.table, self.match.shape[1]
        self.row[ids] = rows
        self.predicate[ids] = t.predicate[rows]
        self.zone[ids] = t.zone[rows]
        match = t.tc_mask[rows[:, None], type_color]
        self.match[ids] = match
        self._grasp_match[ids, :k] = match & t.is_grasp[rows, None]
        self._grow_match[ids] = match & t.is_grow[rows, None]
        self._low[ids], self._high[ids] = t.low[rows], t.high[rows]
        self._any_go = bool(np.count_nonzero(self.zone + 1))
        self._any_grasp = bool(np.count_nonzero(self._grasp_match))
        self._any_grow = bool(np.count_nonzero(self._grow_match))

    def satisfied(
        self, agent_pos: np.ndarray, held: np.ndarray, size: np.ndarray, initial_size: np.ndarray
    ) -> np.ndarray:
        """(N,) bool: the social partner would say the arena's goal of its current state (False without a goal).

        ``held`` (N,) is the held slot or -1, ``size`` / ``initial_size`` (N, K) the current and initial sizes.
        """
        done = self._none
        if self._any_grasp:
            done = self._grasp_match.reshape(-1).take(self._grasp_rows + held)
        if self._any_grow:
            np.subtract(size, initial_size, out=self._delta)
            np.greater(self._delta, GROWTH_EPSILON, out=self._grown)
            self._grown &= self._grow_match
            done = done | any_slot(self._grown)
        if self._any_go:
            inside = (agent_pos > self._low) & (agent_pos < self._high)
            done = done | (inside[:, 0] & inside[:, 1])
        return done
