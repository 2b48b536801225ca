"""Statistics over seeds: mean ± sample std (ddof = 1), Welch's and paired t-tests, a t-test's power (how many seeds
an effect needs), and per-condition tables and curves.

Pure functions of numbers and metric rows (no torch, no run directories), so they are tested on known inputs.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Summary:
    """Mean and sample standard deviation (ddof = 1; NaN for fewer than 2 values) of finite values."""

    mean: float
    std: float
    n: int

    @property
    def sem(self) -> float:
        """Standard error of the mean, std / √n (NaN for fewer than 2 values)."""
        return self.std / math.sqrt(self.n) if self.n > 1 else float("nan")

    def format(self, digits: int = 2, *, sem: bool = False) -> str:
        """``"0.53 ± 0.04"`` (± std, or ± s.e.m. with ``sem``); ``"0.53 (n=1)"`` with one value, ``"–"`` with none."""
        if self.n == 0:
            return "–"
        if self.n == 1:
            return f"{self.mean:.{digits}f} (n=1)"
        return f"{self.mean:.{digits}f} ± {self.sem if sem else self.std:.{digits}f}"


def summarize(values: Iterable[float]) -> Summary:
    """Mean ± sample std of the finite values (NaN values — e.g. an unevaluated metric — are dropped)."""
    finite = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if finite.size == 0:
        return Summary(float("nan"), float("nan"), 0)
    std = float(finite.std(ddof=1)) if finite.size > 1 else float("nan")
    return Summary(float(finite.mean()), std, int(finite.size))


def _finite_array(values: Iterable[float]) -> np.ndarray:
    """The finite values as a float64 array (NaN and ±inf dropped): what the two-sample statistics work on."""
    return np.array([v for v in values if math.isfinite(v)], dtype=np.float64)


class _PValue:
    """The p-value's reading shared by the tests' results: defined or not, and formatted for a report."""

    p: float

    @property
    def defined(self) -> bool:
        return math.isfinite(self.p)

    def format(self) -> str:
        """``"p = 0.012"`` (``"p < 0.001"`` below), or ``"n/a"`` when the test is undefined (n < 2 or no variance)."""
        if not self.defined:
            return "n/a"
        return "p < 0.001" if self.p < 0.001 else f"p = {self.p:.3f}"


@dataclass(frozen=True)
class WelchResult(_PValue):
    """Welch's unequal-variance t-test of mean(a) vs mean(b), two-sided."""

    t: float
    p: float
    df: float
    n_a: int
    n_b: int


def welch(a: Iterable[float], b: Iterable[float]) -> WelchResult:
    """``scipy.stats.ttest_ind(a, b, equal_var=False)`` on the finite values; NaN when undefined."""
    from scipy import stats

    xa, xb = _finite_array(a), _finite_array(b)
    nan = float("nan")
    if xa.size < 2 or xb.size < 2 or (xa.var(ddof=1) == 0 and xb.var(ddof=1) == 0):
        return WelchResult(nan, nan, nan, int(xa.size), int(xb.size))
    with warnings.catch_warnings():  # scipy warns of precision loss on nearly identical samples; p is still usable
        warnings.simplefilter("ignore", RuntimeWarning)
        result = stats.ttest_ind(xa, xb, equal_var=False)
    va, vb = xa.var(ddof=1) / xa.size, xb.var(ddof=1) / xb.size
    df = (va + vb) ** 2 / (va**2 / (xa.size - 1) + vb**2 / (xb.size - 1))  # Welch–Satterthwaite
    return WelchResult(float(result.statistic), float(result.pvalue), float(df), int(xa.size), int(xb.size))


@dataclass(frozen=True)
class PairedResult(_PValue):
    """Paired t-test of mean(a − b) over matched samples (e.g. the same seed in two conditions), two-sided."""

    mean_diff: float
    sem_diff: float
    t: float
    p: float
    n: int
    higher: int
    """How many pairs have a > b."""


def paired(a: Sequence[float], b: Sequence[float]) -> PairedResult:
    """``scipy.stats.ttest_rel(a, b)`` on the pairs where both values are finite; NaN t and p when undefined (fewer
    than 2 pairs, or every difference equal)."""
    from scipy import stats

    if len(a) != len(b):
        raise ValueError(f"paired samples must have equal lengths, got {len(a)} and {len(b)}")
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if math.isfinite(x) and math.isfinite(y)]
    diff = np.array([x - y for x, y in pairs], dtype=np.float64)
    nan = float("nan")
    if diff.size == 0:
        return PairedResult(nan, nan, nan, nan, 0, 0)
    higher = int((diff > 0).sum())
    mean = float(diff.mean())
    if diff.size < 2 or diff.var(ddof=1) == 0:
        return PairedResult(mean, nan, nan, nan, int(diff.size), higher)
    result = stats.ttest_rel([x for x, _ in pairs], [y for _, y in pairs])
    sem = float(diff.std(ddof=1) / math.sqrt(diff.size))
    return PairedResult(mean, sem, float(result.statistic), float(result.pvalue), int(diff.size), higher)


def pooled_std(a: Iterable[float], b: Iterable[float]) -> float:
    """The two samples' pooled standard deviation (each sample's variance with ddof = 1, weighted by its degrees of
    freedom) over their finite values; NaN when either has fewer than 2."""
    xa, xb = _finite_array(a), _finite_array(b)
    if xa.size < 2 or xb.size < 2:
        return float("nan")
    dof = xa.size + xb.size - 2
    return float(math.sqrt(((xa.size - 1) * xa.var(ddof=1) + (xb.size - 1) * xb.var(ddof=1)) / dof))


def two_sample_power(difference: float, std: float, n: int, *, alpha: float = 0.05) -> float:
    """Probability that a two-sided two-sample t-test at level ``alpha``, with ``n`` values per group, rejects
    equal means when the true means differ by ``difference`` and both groups have standard deviation ``std``.

    The noncentral t's mass beyond ±t_crit. With equal group sizes and similar spreads Welch's test has about this
    power, so it is a planning figure for a two-condition study: how many seeds an effect of a given size needs."""
    from scipy import stats

    if n < 2:
        raise ValueError(f"a two-sample t-test needs at least 2 values per group, got n = {n}")
    if not (std > 0 and math.isfinite(std)):
        raise ValueError(f"std must be a positive finite number, got {std}")
    df = 2 * n - 2
    shift = abs(difference) / (std * math.sqrt(2 / n))  # the t statistic's noncentrality
    critical = float(stats.t.ppf(1 - alpha / 2, df))
    upper = float(stats.nct.sf(critical, df, shift))
    lower = float(stats.nct.cdf(-critical, df, shift))  # scipy gives NaN where this tail underflows (a large shift)
    return upper + (lower if math.isfinite(lower) else 0.0)


def detectable_difference(std: float, n: int, *, power: float = 0.8, alpha: float = 0.05) -> float:
    """The smallest true difference in means that ``two_sample_power`` finds with probability ``power`` at ``n``
    values per group (the minimum detectable effect, in the values' own units)."""
    from scipy.optimize import brentq

    if not 0 < power < 1:
        raise ValueError(f"power must lie in (0, 1), got {power}")
    upper = std
    while two_sample_power(upper, std, n, alpha=alpha) < power:
        upper *= 2
    return float(brentq(lambda d: two_sample_power(d, std, n, alpha=alpha) - power, 0.0, upper, xtol=1e-9))


def seeds_needed(difference: float, std: float, *, power: float = 0.8, alpha: float = 0.05,
                 most: int = 1_000_000) -> int:
    """The fewest values per group (≥ 2) at which ``two_sample_power`` reaches ``power`` for ``difference``;
    ``most`` bounds the search (a ValueError beyond it, e.g. for a zero difference)."""
    def enough(n: int) -> bool:
        return two_sample_power(difference, std, n, alpha=alpha) >= power

    if enough(2):
        return 2
    low, high = 2, 4
    while not enough(high):  # power grows with n: double until enough, then bisect
        if high >= most:
            raise ValueError(f"a difference of {difference} at std {std} needs more than {most} values per group")
        low, high = high, min(2 * high, most)
    while high - low > 1:
        mid = (low + high) // 2
        low, high = (low, mid) if enough(mid) else (mid, high)
    return high


def final_value(rows: Sequence[Mapping[str, Any]], key: str, last: int = 1) -> float:
    """Mean of ``key`` over the last ``last`` metric rows that have a finite value of it (NaN if none)."""
    values = [float(r[key]) for r in rows if _finite(r.get(key))]
    return float(np.mean(values[-last:])) if values else float("nan")


def first_reached(rows: Sequence[Mapping[str, Any]], key: str, threshold: float, x_key: str = "episodes") -> float:
    """``x_key`` of the first metric row whose ``key`` is at least ``threshold``: how much training a run took to get
    there (NaN if it never did, so that runs which never reach it drop out of a mean rather than count as fast)."""
    for r in rows:
        if _finite(r.get(key)) and _finite(r.get(x_key)) and float(r[key]) >= threshold:
            return float(r[x_key])
    return float("nan")


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class ConditionRow:
    """One condition of a table: its per-metric summaries and the per-seed values they summarise."""

    condition: str
    summaries: dict[str, Summary]
    values: dict[str, list[float]]


def condition_table(
    groups: Mapping[str, Sequence[Sequence[Mapping[str, Any]]]], metrics: Sequence[str], last: int = 1
) -> list[ConditionRow]:
    """Per condition (its runs' metric rows), the final value of each metric per run, summarised over runs."""
    table = []
    for condition, runs in groups.items():
        values = {m: [final_value(rows, m, last) for rows in runs] for m in metrics}
        table.append(ConditionRow(condition, {m: summarize(v) for m, v in values.items()}, values))
    return table


def welch_against(table: Sequence[ConditionRow], reference: str, metric: str) -> dict[str, WelchResult]:
    """Welch tests of every other condition against ``reference`` on ``metric``."""
    ref = next((r for r in table if r.condition == reference), None)
    if ref is None:
        raise KeyError(f"no condition {reference!r} in the table ({', '.join(r.condition for r in table)})")
    return {r.condition: welch(r.values[metric], ref.values[metric]) for r in table if r.condition != reference}


@dataclass(frozen=True)
class Curve:
    """A metric against ``x`` (epochs or episodes), mean and std over the runs that reached each point."""

    x: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    n: np.ndarray

    @property
    def sem(self) -> np.ndarray:
        """Standard error of the mean at each point, std / √n (0 where fewer than 2 runs, as ``std``)."""
        return self.std / np.sqrt(np.maximum(self.n, 1))


def curve(runs: Sequence[Sequence[Mapping[str, Any]]], key: str, x_key: str = "episodes") -> Curve:
    """Mean ± std of ``key`` at each value of ``x_key`` over runs (runs of unequal length are averaged where
    present, so ``n`` may fall at the end)."""
    points: dict[float, list[float]] = {}
    for rows in runs:
        for r in rows:
            if _finite(r.get(key)) and _finite(r.get(x_key)):
                points.setdefault(float(r[x_key]), []).append(float(r[key]))
    xs = sorted(points)
    stats = [summarize(points[x]) for x in xs]
    return Curve(np.array(xs), np.array([s.mean for s in stats]),
                 np.array([0.0 if s.n < 2 else s.std for s in stats]), np.array([s.n for s in stats]))
