"""The reward's judgements of stored transitions, kept until the reward function changes
(docs/agent.md, Judgement cache).

Hindsight relabelling scores every sampled transition against 50 candidate goals. Between two reward updates a
(state, goal) judgement cannot change, and sampling by goal (goal uniform, then an episode of that goal) draws some
transitions again and again (those of rarely reached goals) and most others once or twice: in a study run at 1,800
episodes, one reward period's 1.28M sampled transitions are only 48k distinct ones. A row is therefore judged on the
goals asked (renting) or on every goal the cache knows in one batched call (buying), after which later samples read
it. The caller may say how often each row is expected to be asked before the next reward update (sampling by goal
makes that known: :meth:`EpisodeReplay.draw_probabilities`); a row is bought as soon as those asks would cost at
least the price of every goal, which comes within a few percent of the best choice made in hindsight. Otherwise, or
when the expectation was too low, a row is bought once the pairs spent on it reach that price: this break-even rule
spends at most twice the pairs of the best choice, for rows sampled once as for rows sampled a thousand times. A
goal the cache has not seen adds a column; rows are completed for it the next time they are asked for it.

Keys are (global episode id, step judged); an episode's slot in the replay ring locates its rows, and the stored
episode id tells a reused slot from the episode that held it before.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch

#: (m, 240) states × G goal strings → (m, G) bool judgements.
JudgeFn = Callable[[torch.Tensor, Sequence[str]], np.ndarray]

_UNKNOWN = -1


class JudgementCache:
    """Judgements of stored (transition, goal) pairs for one version of the reward function."""

    def __init__(self, capacity_episodes: int, steps: int) -> None:
        self.capacity, self.width = capacity_episodes, steps + 1  # judged states are s_0 .. s_T
        self._row_of = np.full((capacity_episodes, self.width), -1, dtype=np.int32)
        self._row_episode = np.zeros(0, dtype=np.int64)
        self._spent = np.zeros(0, dtype=np.int64)  # pairs judged on the row so far (its rent)
        self._values = np.zeros((0, 0), dtype=np.int8)  # −1 unknown, 0 not reached, 1 reached
        self._rows = 0
        self._column: dict[str, int] = {}
        self._goals: list[str] = []
        self.judged_pairs = 0
        """Pairs the reward function was called on since the cache was made (to measure what it saves)."""
        self.looked_up_pairs = 0
        """Pairs asked for since the cache was made."""

    def clear(self) -> None:
        """Forget every judgement (call whenever the reward function changes)."""
        self._row_of.fill(-1)
        self._rows = 0  # rows are reset to unknown as they are handed out again

    def __len__(self) -> int:
        """Transitions with a row."""
        return self._rows

    def judge(
        self,
        episode_ids: np.ndarray,
        steps: np.ndarray,
        states: torch.Tensor,
        goals: Sequence[str],
        judge_fn: JudgeFn,
        expected_asks: np.ndarray | None = None,
    ) -> np.ndarray:
        """(n, C) bool: whether ``states`` (state ``steps[i]`` of episode ``episode_ids[i]``) reach ``goals``.

        Rows missing any asked goal are judged by ``judge_fn``: against every goal the cache knows (one call) when
        ``expected_asks[i]`` (this ask included, until the next :meth:`clear`) times the goals asked reaches the
        goals known, or when the pairs already spent on the row do; against the asked goals otherwise.
        """
        episode_ids = np.asarray(episode_ids, dtype=np.int64)
        steps = np.asarray(steps, dtype=np.int64)
        rows = self._rows_for(episode_ids, steps)
        columns = self._columns_for(goals)
        values = self._values[rows[:, None], columns[None, :]]
        need = np.flatnonzero((values == _UNKNOWN).any(axis=1))
        self.looked_up_pairs += values.size
        if need.size:
            todo, first = np.unique(rows[need], return_index=True)
            # Buy (every goal) when the expected asks or the pairs spent reach the price of every goal; else rent.
            buy = self._spent[todo] >= len(self._goals)
            if expected_asks is not None:
                expected = np.asarray(expected_asks, dtype=np.float64)[need[first]]
                buy |= expected * len(goals) >= len(self._goals)
            every = np.arange(len(self._goals))
            for subset, goals_judged, target in ((~buy, list(goals), columns), (buy, list(self._goals), every)):
                if subset.any():
                    picked = torch.from_numpy(need[first[subset]])
                    judged = np.asarray(judge_fn(states[picked], goals_judged), dtype=bool)
                    self._values[todo[subset][:, None], target[None, :]] = judged
                    self._spent[todo[subset]] += len(goals_judged)
                    self.judged_pairs += judged.size
            values[need] = self._values[rows[need][:, None], columns[None, :]]  # the other rows were complete
        return values == 1

    def _rows_for(self, episode_ids: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """Each key's row, allocating (unknown) rows for keys without a current one."""
        slots = episode_ids % self.capacity
        rows = self._row_of[slots, steps].astype(np.int64)
        stale = rows < 0
        stale[~stale] = self._row_episode[rows[~stale]] != episode_ids[~stale]
        if stale.any():
            keys = episode_ids[stale] * self.width + steps[stale]
            unique, inverse = np.unique(keys, return_inverse=True)
            new = self._allocate(unique.size)
            self._row_episode[new] = unique // self.width
            self._row_of[(unique // self.width) % self.capacity, unique % self.width] = new
            rows[stale] = new[inverse.reshape(-1)]
        return rows

    def _allocate(self, n: int) -> np.ndarray:
        """``n`` fresh rows, all unknown (the storage grows by doubling)."""
        needed = self._rows + n
        if needed > self._values.shape[0]:
            size = max(needed, 2 * self._values.shape[0], 1024)
            values = np.full((size, self._values.shape[1]), _UNKNOWN, dtype=np.int8)
            values[: self._rows] = self._values[: self._rows]
            self._values = values
            episode = np.zeros(size, dtype=np.int64)
            episode[: self._rows] = self._row_episode[: self._rows]
            self._row_episode = episode
            spent = np.zeros(size, dtype=np.int64)
            spent[: self._rows] = self._spent[: self._rows]
            self._spent = spent
        new = np.arange(self._rows, needed)
        self._values[new] = _UNKNOWN
        self._spent[new] = 0
        self._rows = needed
        return new

    def _columns_for(self, goals: Sequence[str]) -> np.ndarray:
        """Each goal's column, adding (unknown) columns for goals not seen yet."""
        for goal in goals:
            if goal not in self._column:
                self._column[goal] = len(self._goals)
                self._goals.append(goal)
        if len(self._goals) > self._values.shape[1]:
            size = max(len(self._goals), 2 * self._values.shape[1], 64)
            values = np.full((self._values.shape[0], size), _UNKNOWN, dtype=np.int8)
            values[:, : self._values.shape[1]] = self._values
            self._values = values
        return np.fromiter((self._column[g] for g in goals), dtype=np.int64, count=len(goals))


__all__ = ["JudgeFn", "JudgementCache"]
