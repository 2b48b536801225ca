"""Statistics over seeds: mean ± sample std (ddof = 1), Welch's t-test, and per-condition tables and curves.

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

    xa = np.array([v for v in a if math.isfinite(v)], dtype=np.float64)
    xb = np.array([v for v in b if math.isfinite(v)], dtype=np.float64)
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


def final_value(rows: Sequence[Mapping[str, Any]], key: str, last: int = 1) -> float:
    """Mean of ``key`` over the last ``last`` metric rows that have a finite value of it (NaN if none)."""
    values = [float(r[key]) for r in rows if _finite(r.get(key))]
    return float(np.mean(values[-last:])) if values else float("nan")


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
