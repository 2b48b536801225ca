"""Matched practice: does imagination cost train-goal SR only because it takes episodes away from train goals?

From the onset an imagining agent targets an imagined goal with probability p, so after E episodes it has targeted
train goals in about ``onset + (1 - p)(E - onset)`` of them; a reference agent (no imagination) in all E. If
imagination's only cost is that lost practice, the treatment's train SR at E equals the reference's at that matched
count. This compares the two from per-epoch metric rows, seed by seed.

Pure functions of metric rows (no torch, no run directories), tested on known inputs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imagine_phys.experiments.aggregate import PairedResult, paired

#: The metrics compared at matched practice: the train SR and its predicates (is the cost only lost practice?),
#: then the test SR and the types imagination is meant to lift (what it adds at equal train-goal practice).
PRACTICE_METRICS = ("sr_train", "sr_go", "sr_grasp", "sr_grow", "sr_test", "sr_type4", "sr_type5")
#: The train-goal metrics among them (plotted against train-goal episodes).
TRAIN_PRACTICE_METRICS = PRACTICE_METRICS[:4]


def train_goal_episodes(episodes: np.ndarray | Sequence[float], *, onset: float | None,
                        imagined_probability: float) -> np.ndarray:
    """Expected episodes that targeted a train goal by each episode count: all of them before ``onset`` (or with no
    onset), a share 1 − ``imagined_probability`` of those after it."""
    if not 0.0 <= imagined_probability <= 1.0:
        raise ValueError(f"imagined_probability must be in [0, 1], got {imagined_probability}")
    counts = np.asarray(episodes, dtype=np.float64)
    if onset is None:
        return counts
    return np.where(counts <= onset, counts, onset + (1.0 - imagined_probability) * (counts - onset))


def value_at(rows: Sequence[Mapping[str, Any]], metric: str, episodes: float) -> float:
    """``metric`` of the rows linearly interpolated at ``episodes`` (rows in episode order, with ``episodes``)."""
    xs = np.array([float(r["episodes"]) for r in rows], dtype=np.float64)
    ys = np.array([float(r[metric]) for r in rows], dtype=np.float64)
    if xs.size == 0:
        raise ValueError("no metric rows to interpolate")
    if episodes < xs[0] or episodes > xs[-1]:
        raise ValueError(f"{episodes:,.0f} episodes lies outside the rows' {xs[0]:,.0f}..{xs[-1]:,.0f}")
    return float(np.interp(episodes, xs, ys))


@dataclass(frozen=True)
class MatchedPractice:
    """One metric, seed by seed: the treatment's last value, the reference's at the treatment's train-goal episodes
    (``matched_episodes``) and at the same episode count, and the paired test of treatment − matched reference."""

    metric: str
    seeds: tuple[int, ...]
    episodes: float
    matched_episodes: float
    treatment: tuple[float, ...]
    reference_matched: tuple[float, ...]
    reference_same: tuple[float, ...]

    @property
    def gap_same(self) -> tuple[float, ...]:
        """Treatment − reference at the same number of episodes (imagination's whole cost or gain)."""
        return tuple(t - r for t, r in zip(self.treatment, self.reference_same, strict=True))

    @property
    def gap_matched(self) -> tuple[float, ...]:
        """Treatment − reference at the same number of train-goal episodes (what lost practice leaves unexplained)."""
        return tuple(t - r for t, r in zip(self.treatment, self.reference_matched, strict=True))

    @property
    def matched_test(self) -> PairedResult:
        """The paired t-test of the treatment against the reference at matched practice, over the seeds."""
        return paired(self.treatment, self.reference_matched)

    def to_json(self) -> dict[str, Any]:
        test = self.matched_test
        return {"metric": self.metric, "seeds": list(self.seeds), "episodes": self.episodes,
                "matched_episodes": self.matched_episodes, "treatment": list(self.treatment),
                "reference_matched": list(self.reference_matched), "reference_same": list(self.reference_same),
                "gap_same": list(self.gap_same), "gap_matched": list(self.gap_matched),
                "gap_matched_p": test.p if test.defined else None}


def matched_practice(reference: Mapping[int, Sequence[Mapping[str, Any]]],
                     treatment: Mapping[int, Sequence[Mapping[str, Any]]], *, onset: float | None,
                     imagined_probability: float, metrics: Sequence[str] = PRACTICE_METRICS) -> list[MatchedPractice]:
    """Per metric, the treatment's last logged value against the reference's at matched practice, over the seeds
    with rows in both (``{seed: metric rows}``); metrics some row lacks are left out. The treatment's last row sets
    the episode count, which every reference run must reach."""
    seeds = tuple(sorted(s for s in set(reference) & set(treatment) if reference[s] and treatment[s]))
    if not seeds:
        return []
    ends = {float(treatment[s][-1]["episodes"]) for s in seeds}
    if len(ends) != 1:
        raise ValueError(f"the treatment's runs end at different episode counts {sorted(ends)}: compare equal budgets")
    episodes = ends.pop()
    matched = float(train_goal_episodes([episodes], onset=onset, imagined_probability=imagined_probability)[0])
    out = []
    for metric in metrics:
        if not all(metric in r for s in seeds for r in (*reference[s], treatment[s][-1])):
            continue
        out.append(MatchedPractice(
            metric, seeds, episodes, matched,
            treatment=tuple(float(treatment[s][-1][metric]) for s in seeds),
            reference_matched=tuple(value_at(reference[s], metric, matched) for s in seeds),
            reference_same=tuple(value_at(reference[s], metric, episodes) for s in seeds)))
    return out


#: The metric-row key ``with_train_goal_episodes`` adds.
TRAIN_GOAL_EPISODES = "train_goal_episodes"


def with_train_goal_episodes(rows: Sequence[Mapping[str, Any]], *, onset: float | None,
                             imagined_probability: float) -> list[dict[str, Any]]:
    """Copies of metric rows with ``train_goal_episodes`` (see ``train_goal_episodes``), to plot SR against practice."""
    counts = train_goal_episodes([float(r["episodes"]) for r in rows], onset=onset,
                                 imagined_probability=imagined_probability)
    return [{**r, TRAIN_GOAL_EPISODES: float(c)} for r, c in zip(rows, counts, strict=True)]
