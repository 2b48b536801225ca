"""Aggregation over seeds on known inputs: mean ± sample std, Welch's t-test, final values, tables and curves."""

import math

import numpy as np
import pytest

from imagine_phys.experiments.aggregate import (
    condition_table,
    curve,
    final_value,
    summarize,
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
