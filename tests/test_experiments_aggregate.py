"""Aggregation over seeds on known inputs: mean ± sample std, Welch's t-test, a t-test's power and the seeds an
effect needs (against Cohen's tables and a simulation), final values, tables and curves."""

import math

import numpy as np
import pytest

from imagine_phys.experiments.aggregate import (
    condition_table,
    curve,
    detectable_difference,
    final_value,
    first_reached,
    pooled_std,
    seeds_needed,
    summarize,
    two_sample_power,
    welch,
    welch_against,
)


def test_summary_is_mean_and_sample_std() -> None:
    s = summarize([1.0, 2.0, 3.0, 4.0])
    assert s.mean == 2.5
    assert s.std == pytest.approx(math.sqrt(5 / 3))  # ddof = 1: sum of squares 5 over n - 1 = 3
    assert s.n == 4
    assert s.format() == "2.50 ± 1.29"
    assert s.sem == pytest.approx(math.sqrt(5 / 3) / 2)  # std / √4
    assert s.format(sem=True) == "2.50 ± 0.65"


def test_summary_drops_nan_and_handles_small_samples() -> None:
    assert summarize([0.5, float("nan"), None]).n == 1  # type: ignore[list-item]
    one = summarize([0.5])
    assert one.mean == 0.5 and math.isnan(one.std) and one.format() == "0.50 (n=1)"
    assert math.isnan(one.sem) and one.format(sem=True) == "0.50 (n=1)"
    empty = summarize([])
    assert empty.n == 0 and math.isnan(empty.mean) and empty.format() == "–"


def test_welch_matches_hand_computation() -> None:
    # means 0.85 and 0.575, variances 0.0025 and 0.0125/3: se² = 0.0025/3 + 0.0125/12 = 0.001875
    r = welch([0.8, 0.9, 0.85], [0.5, 0.6, 0.55, 0.65])
    assert r.t == pytest.approx(0.275 / math.sqrt(0.001875))
    assert r.t == pytest.approx(6.350853, abs=1e-6)
    assert r.df == pytest.approx(0.001875**2 / ((0.0025 / 3) ** 2 / 2 + (0.0125 / 12) ** 2 / 3))
    assert r.p == pytest.approx(0.0014733, abs=1e-7)
    assert (r.n_a, r.n_b) == (3, 4)
    assert r.format() == "p = 0.001"


def test_welch_second_known_case_and_symmetry() -> None:
    r = welch([1, 2, 3, 4, 5], [2, 4, 6, 8, 10])
    assert r.t == pytest.approx(-3 / math.sqrt(2.5))  # se² = 2.5/5 + 10/5
    assert r.df == pytest.approx(6.25 / 1.0625)
    assert r.p == pytest.approx(0.1075312, abs=1e-7)
    flipped = welch([2, 4, 6, 8, 10], [1, 2, 3, 4, 5])
    assert flipped.t == pytest.approx(-r.t) and flipped.p == pytest.approx(r.p)


def test_welch_undefined_cases() -> None:
    assert not welch([0.5], [0.1, 0.2]).defined  # one seed
    assert not welch([0.5, 0.5], [0.5, 0.5]).defined  # no variance at all
    assert welch([0.5], [0.1, 0.2]).format() == "n/a"
    assert welch([1.0, float("nan"), 2.0], [3.0, 4.0]).n_a == 2


def test_pooled_std_weights_each_sample_by_its_degrees_of_freedom() -> None:
    a, b = [0.1, 0.3, 0.5], [0.2, 0.6]
    expected = math.sqrt((2 * np.var(a, ddof=1) + 1 * np.var(b, ddof=1)) / 3)
    assert pooled_std(a, b) == pytest.approx(expected)
    assert pooled_std([1.0, 2.0], [3.0, 4.0]) == pytest.approx(math.sqrt(0.5))
    assert pooled_std([1.0, float("nan"), 2.0], [3.0, 4.0]) == pytest.approx(math.sqrt(0.5))  # NaN dropped
    assert math.isnan(pooled_std([1.0], [3.0, 4.0]))


def test_power_matches_cohens_tables() -> None:
    # Cohen (1988), two-sided alpha 0.05, power 0.80: d = 0.5 needs 64 per group, d = 0.8 needs 26, d = 1.0 needs 17
    assert two_sample_power(0.5, 1.0, 64) == pytest.approx(0.80, abs=0.005)
    assert [seeds_needed(d, 1.0) for d in (0.5, 0.8, 1.0)] == [64, 26, 17]
    assert seeds_needed(5.0, 0.1) == 2  # a huge effect is found with the fewest values a t-test takes
    assert two_sample_power(0.0, 1.0, 10) == pytest.approx(0.05)  # no effect: rejects at the test's level
    assert two_sample_power(-0.5, 1.0, 64) == pytest.approx(two_sample_power(0.5, 1.0, 64))  # two-sided
    # the effect scales with the spread: a gain of 0.10 at std 0.2 is d = 0.5
    assert seeds_needed(0.10, 0.2) == 64
    assert detectable_difference(1.0, 64) == pytest.approx(0.5, abs=0.003)
    assert two_sample_power(detectable_difference(0.15, 5), 0.15, 5) == pytest.approx(0.8)
    assert detectable_difference(0.15, 5, power=0.9) > detectable_difference(0.15, 5) > detectable_difference(0.15, 10)


def test_power_agrees_with_a_simulated_t_test() -> None:
    from scipy import stats

    rng = np.random.default_rng(0)
    trials, n, gain, std = 4000, 5, 0.3, 0.15
    a = rng.normal(gain, std, size=(trials, n))
    b = rng.normal(0.0, std, size=(trials, n))
    rejected = float(np.mean(stats.ttest_ind(a, b, axis=1).pvalue < 0.05))
    assert rejected == pytest.approx(two_sample_power(gain, std, n), abs=0.025)  # ~3.5 binomial s.e.


def test_power_refuses_what_it_cannot_compute() -> None:
    with pytest.raises(ValueError, match="at least 2 values per group"):
        two_sample_power(0.1, 0.2, 1)
    with pytest.raises(ValueError, match="positive finite"):
        two_sample_power(0.1, 0.0, 5)
    with pytest.raises(ValueError, match="power must lie"):
        detectable_difference(0.2, 5, power=1.0)
    with pytest.raises(ValueError, match="more than 1000 values per group"):
        seeds_needed(0.0, 0.2, most=1000)


def test_final_value_skips_unevaluated_rows() -> None:
    rows = [{"epoch": 0, "sr": 0.1}, {"epoch": 1, "sr": 0.3}, {"epoch": 2, "sr": float("nan")}, {"epoch": 3}]
    assert final_value(rows, "sr") == 0.3
    assert final_value(rows, "sr", last=2) == pytest.approx(0.2)
    assert math.isnan(final_value(rows, "missing"))


def test_condition_table_and_welch_against_reference() -> None:
    groups = {
        "none": [[{"sr_test": 0.5}, {"sr_test": 0.55}], [{"sr_test": 0.6}], [{"sr_test": 0.65}], [{"sr_test": 0.5}]],
        "cgh": [[{"sr_test": 0.8}], [{"sr_test": 0.9}], [{"sr_test": 0.85}]],
    }
    table = condition_table(groups, ["sr_test"])
    assert [r.condition for r in table] == ["none", "cgh"]
    assert table[0].values["sr_test"] == [0.55, 0.6, 0.65, 0.5]
    assert table[0].summaries["sr_test"].mean == pytest.approx(0.575)
    tests = welch_against(table, "none", "sr_test")
    assert set(tests) == {"cgh"}
    assert tests["cgh"].p == pytest.approx(0.0014733, abs=1e-7)
    with pytest.raises(KeyError):
        welch_against(table, "oracle", "sr_test")


def test_curve_averages_where_runs_are_present() -> None:
    a = [{"episodes": 10, "k": 1.0}, {"episodes": 20, "k": 3.0}]
    b = [{"episodes": 10, "k": 3.0}]
    c = curve([a, b], "k")
    np.testing.assert_array_equal(c.x, [10, 20])
    np.testing.assert_allclose(c.mean, [2.0, 3.0])
    np.testing.assert_allclose(c.std, [math.sqrt(2.0), 0.0])
    np.testing.assert_array_equal(c.n, [2, 1])
    np.testing.assert_allclose(c.sem, [1.0, 0.0])  # √2 / √2; one run has no spread


def test_first_reached_is_the_first_logged_point_at_the_threshold() -> None:
    rows = [{"episodes": 600, "sr_train": float("nan")}, {"episodes": 1200, "sr_train": 0.4},
            {"episodes": 1800, "sr_train": 0.5}, {"episodes": 2400, "sr_train": 0.3}, {"episodes": 3000}]
    assert first_reached(rows, "sr_train", 0.5) == 1800.0  # reaching it exactly counts; a later dip does not undo it
    assert first_reached(rows, "sr_train", 0.4) == 1200.0  # NaN rows are skipped, not read as reached
    assert math.isnan(first_reached(rows, "sr_train", 0.6))
