"""Matched practice: the treatment's train SR against the reference's at the same number of train-goal episodes."""

from __future__ import annotations

import numpy as np
import pytest

from imagine_phys.experiments.practice import (
    TRAIN_GOAL_EPISODES,
    matched_practice,
    train_goal_episodes,
    value_at,
    with_train_goal_episodes,
)


def rows(sr_of_practice, *, onset: float | None, p: float, epochs: int = 10, per_epoch: int = 600) -> list[dict]:
    """Metric rows whose SRs are ``sr_of_practice`` of the episodes that targeted a train goal."""
    episodes = [per_epoch * (e + 1) for e in range(epochs)]
    practice = train_goal_episodes(episodes, onset=onset, imagined_probability=p)
    return [{"episodes": float(n), "sr_train": sr_of_practice(x), "sr_grasp": sr_of_practice(x) / 2}
            for n, x in zip(episodes, practice, strict=True)]


def test_train_goal_episodes_counts_every_episode_before_the_onset_and_one_minus_p_after() -> None:
    counts = train_goal_episodes([600, 1800, 2400, 6000], onset=1800, imagined_probability=0.5)
    np.testing.assert_allclose(counts, [600, 1800, 2100, 3900])
    np.testing.assert_allclose(train_goal_episodes([600, 6000], onset=None, imagined_probability=0.5), [600, 6000])
    np.testing.assert_allclose(train_goal_episodes([6000], onset=0, imagined_probability=1.0), [0])
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        train_goal_episodes([600], onset=0, imagined_probability=1.5)


def test_value_at_interpolates_and_refuses_to_extrapolate() -> None:
    r = [{"episodes": 600.0, "sr_train": 0.2}, {"episodes": 1200.0, "sr_train": 0.4}]
    assert value_at(r, "sr_train", 900) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="outside"):
        value_at(r, "sr_train", 1800)


def test_a_cost_that_is_only_lost_practice_leaves_no_matched_gap() -> None:
    def learn(x: float) -> float:  # the same learning curve in practice for both conditions
        return 1.0 - np.exp(-x / 3000.0)

    reference = {s: rows(learn, onset=None, p=0.5) for s in (0, 1, 2)}
    treatment = {s: rows(learn, onset=1800, p=0.5) for s in (0, 1, 2)}
    block = {m.metric: m for m in matched_practice(reference, treatment, onset=1800, imagined_probability=0.5)}
    assert set(block) == {"sr_train", "sr_grasp"}  # Go and Grow are not logged here: left out
    m = block["sr_train"]
    assert m.seeds == (0, 1, 2) and m.episodes == 6000 and m.matched_episodes == pytest.approx(3900)
    assert all(g < -0.1 for g in m.gap_same)  # imagination's whole cost at the same episodes
    np.testing.assert_allclose(m.gap_matched, 0.0, atol=0.02)  # all of it is lost practice (up to interpolation)
    assert m.to_json()["gap_matched"] == pytest.approx(list(m.gap_matched))


def test_a_cost_beyond_lost_practice_shows_as_a_matched_gap() -> None:
    def learn(x: float) -> float:
        return min(1.0, x / 6000.0)

    reference = {s: rows(learn, onset=None, p=0.5) for s in (0, 1, 2)}
    treatment = {s: [{**r, "sr_train": r["sr_train"] - 0.1 - 0.01 * s} for r in rows(learn, onset=1800, p=0.5)]
                 for s in (0, 1, 2)}
    (m,) = [m for m in matched_practice(reference, treatment, onset=1800, imagined_probability=0.5)
            if m.metric == "sr_train"]
    np.testing.assert_allclose(m.gap_matched, [-0.10, -0.11, -0.12], atol=1e-9)
    assert m.to_json()["gap_matched_p"] < 0.01


def test_unequal_treatment_budgets_are_refused_and_unpaired_seeds_dropped() -> None:
    reference = {0: rows(lambda x: x / 6000, onset=None, p=0.5), 1: rows(lambda x: x / 6000, onset=None, p=0.5)}
    treatment = {0: rows(lambda x: x / 6000, onset=1800, p=0.5), 2: rows(lambda x: x / 6000, onset=1800, p=0.5)}
    (m, _) = matched_practice(reference, treatment, onset=1800, imagined_probability=0.5)
    assert m.seeds == (0,)
    treatment[1] = rows(lambda x: x / 6000, onset=1800, p=0.5, epochs=5)
    with pytest.raises(ValueError, match="equal budgets"):
        matched_practice(reference, treatment, onset=1800, imagined_probability=0.5)
    assert matched_practice({}, treatment, onset=1800, imagined_probability=0.5) == []


def test_with_train_goal_episodes_adds_the_practice_column_to_copies() -> None:
    original = rows(lambda x: 0.5, onset=None, p=0.5, epochs=4)
    out = with_train_goal_episodes(original, onset=1200, imagined_probability=0.25)
    assert [r[TRAIN_GOAL_EPISODES] for r in out] == pytest.approx([600, 1200, 1650, 2100])
    assert TRAIN_GOAL_EPISODES not in original[0] and out[0]["sr_train"] == 0.5
