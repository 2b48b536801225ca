"""Markdown tables, JSON and figures from aggregated results (matplotlib with the Agg backend, imported lazily).

``write_condition_report`` is the common report of a set of runs grouped by condition (a sweep, an imagination
study): a table of final metrics (mean ± std over seeds), Welch tests against a reference condition, and curves.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from imagine_phys.experiments.aggregate import ConditionRow, Curve, WelchResult, condition_table, curve, welch_against
from imagine_phys.experiments.runs import RunRecord

#: Column headers of the usual metrics.
LABELS: dict[str, str] = {
    "sr_train": "SR train", "sr_test": "SR test", "sr_type1": "type 1", "sr_type2": "type 2", "sr_type3": "type 3",
    "sr_type4": "type 4", "sr_type5": "type 5", "sr_go": "Go", "sr_grasp": "Grasp", "sr_grow": "Grow",
    "reward_f1": "reward F1", "ic_train": "IC train", "ic_test": "IC test", "ic_extra": "IC extra",
    "known_train": "known ∩ G_train", "imagined": "imagined", "imagined_test": "imagined ∩ G_test",
    "episodes": "episodes", "known": "known goals", "imagined_other": "imagined ∉ G_test",
    "imagination_coverage": "coverage", "imagination_precision": "precision",
}
SR_METRICS = ("sr_train", "sr_test", "sr_type1", "sr_type2", "sr_type3", "sr_type4", "sr_type5")
COUNT_METRICS = ("reward_f1", "ic_train", "ic_test", "ic_extra", "known_train", "imagined", "imagined_test")
DISCOVERY_METRICS = ("known_train", "imagined", "imagined_test")
COUNT_KEYS = frozenset({"ic_train", "ic_test", "ic_extra", "known_train", "known", "imagined", "imagined_test",
                        "imagined_other", "episodes"})


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def digits_for(metric: str) -> int:
    return 0 if metric in COUNT_KEYS else 2


def summary_markdown(table: Sequence[ConditionRow], metrics: Sequence[str]) -> str:
    """One row per condition: n runs and mean ± std of each metric."""
    header = ["condition", "n", *(LABELS.get(m, m) for m in metrics)]
    rows = [[r.condition, str(max((s.n for s in r.summaries.values()), default=0)),
             *(r.summaries[m].format(digits_for(m)) for m in metrics)] for r in table]
    return markdown_table(header, rows)


def welch_markdown(table: Sequence[ConditionRow], reference: str, metrics: Sequence[str]) -> str:
    """Welch's t-test (two-sided) of each condition against ``reference``, per metric."""
    tests = {m: welch_against(table, reference, m) for m in metrics}
    header = ["condition vs " + reference, *(LABELS.get(m, m) for m in metrics)]
    rows = [[r.condition, *(_welch_cell(tests[m][r.condition]) for m in metrics)]
            for r in table if r.condition != reference]
    return markdown_table(header, rows)


def _welch_cell(result: WelchResult) -> str:
    return result.format() if not result.defined else f"t = {result.t:.2f}, {result.format()}"


def table_json(table: Sequence[ConditionRow]) -> list[dict[str, Any]]:
    return [{"condition": r.condition, "values": r.values,
             "summary": {m: _clean(asdict(s)) for m, s in r.summaries.items()}} for r in table]


def _clean(value: Any) -> Any:
    """NaN → None so the JSON is standard."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(data), indent=2) + "\n")


# ---------------------------------------------------------------------------------------------- figures
def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path, dpi: int = 110) -> Path:
    """Lay out, write (parent folders created) and close a figure; returns ``path``."""
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


def plot_curves(
    panels: Mapping[str, Mapping[str, Curve]], path: Path, *, x_label: str = "episodes", columns: int = 3,
    band: str = "std", marks: Mapping[str, float] | None = None,
) -> Path:
    """One panel per metric, one line per condition with a ± std band (``band="sem"``: ± s.e.m.), and a dashed
    vertical line at each of ``marks`` (label → x, e.g. an imagination onset)."""
    if band not in ("std", "sem"):
        raise ValueError(f"band must be 'std' or 'sem', got {band!r}")
    plt = pyplot()
    n = len(panels)
    cols = min(columns, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax, (metric, curves) in zip(axes.flat, panels.items(), strict=False):
        for condition, c in curves.items():
            if len(c.x) == 0:
                continue
            spread = c.sem if band == "sem" else c.std
            ax.plot(c.x, c.mean, marker="o", markersize=3, label=condition)
            ax.fill_between(c.x, c.mean - spread, c.mean + spread, alpha=0.2)
        for label, x in (marks or {}).items():
            ax.axvline(x, color="grey", linestyle="--", linewidth=1, label=label)
        ax.set_title(LABELS.get(metric, metric))
        ax.set_xlabel(x_label)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    if axes.flat[0].get_legend_handles_labels()[0]:
        axes.flat[0].legend(fontsize=8)
    return save_figure(fig, path)


def plot_bars(
    table: Sequence[ConditionRow], metrics: Sequence[str], path: Path, *, title: str = "",
    labels: Mapping[str, str] | None = None,
) -> Path:
    """Grouped bars: metrics on the x axis, one bar per condition, error bars = std over seeds."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(metrics) * max(1, len(table)) / 2 + 3), 3.6))
    width = 0.8 / max(1, len(table))
    x = np.arange(len(metrics))
    for i, row in enumerate(table):
        means = [row.summaries[m].mean for m in metrics]
        stds = [0.0 if row.summaries[m].n < 2 else row.summaries[m].std for m in metrics]
        ax.bar(x + (i - (len(table) - 1) / 2) * width, means, width, yerr=stds, capsize=3, label=row.condition)
    names = {**LABELS, **(labels or {})}
    ax.set_xticks(x, [names.get(m, m) for m in metrics])
    ax.set_ylim(0, 1.05 if all(m.startswith("sr_") or m == "reward_f1" for m in metrics) else None)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return save_figure(fig, path)


def plot_matrix(
    mean: np.ndarray, std: np.ndarray, rows: Sequence[str], cols: Sequence[str], path: Path, *, title: str = ""
) -> Path:
    """A heatmap of values in [0, 1] annotated ``mean ± std``."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(1.25 * len(cols) + 2.5, 0.8 * len(rows) + 1.6))
    im = ax.imshow(mean, vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
    for i in range(len(rows)):
        for j in range(len(cols)):
            text = "–" if not math.isfinite(mean[i, j]) else f"{mean[i, j]:.2f}\n±{np.nan_to_num(std[i, j]):.2f}"
            ax.text(j, i, text, ha="center", va="center", fontsize=8,
                    color="white" if (math.isfinite(mean[i, j]) and mean[i, j] < 0.6) else "black")
    ax.set_xticks(range(len(cols)), cols, rotation=30, ha="right")
    ax.set_yticks(range(len(rows)), rows)
    ax.set_title(title)
    fig.colorbar(im, ax=ax, fraction=0.04)
    return save_figure(fig, path)


# ---------------------------------------------------------------------------------------------- reports
def write_condition_report(
    groups: Mapping[str, Sequence[RunRecord]],
    out: Path,
    *,
    title: str,
    budget: Sequence[str] = (),
    reference: str | None = None,
    metrics: Sequence[str] = (*SR_METRICS, *COUNT_METRICS),
    welch_metrics: Sequence[str] = ("sr_train", "sr_test", "sr_type5"),
    curve_metrics: Sequence[str] = ("sr_test", "reward_f1", *DISCOVERY_METRICS, "ic_test"),
    prefix: str = "",
) -> str:
    """Tables (final epoch, mean ± std over seeds), Welch tests vs ``reference`` (default: the first condition)
    and curves, as ``{prefix}summary.md`` / ``.json`` and ``{prefix}curves.png`` under ``out``; returns the text."""
    out.mkdir(parents=True, exist_ok=True)
    rows_of = {name: [r.rows for r in runs] for name, runs in groups.items()}
    table = condition_table(rows_of, metrics)
    lines = [f"# {title}\n\n"]
    if budget:
        lines += ["Budget:\n\n", *(f"- {b}\n" for b in budget), "\n"]
    lines += ["Final-epoch values, mean ± sample std over seeds (SR: greedy evaluation episodes per goal at the end "
              "of the epoch; IC: interesting interactions over that epoch's training episodes).\n\n"]
    lines += [summary_markdown(table, metrics[: len(SR_METRICS)] if len(metrics) > 8 else metrics)]
    if len(metrics) > 8:
        lines += ["\n", summary_markdown(table, metrics[len(SR_METRICS):])]
    reference = reference or next(iter(groups), None)
    if reference is not None and len(groups) > 1:
        lines += [f"\nWelch's t-test (two-sided, unequal variances) against `{reference}`:\n\n",
                  welch_markdown(table, reference, welch_metrics)]
    figure = out / f"{prefix}curves.png"
    panels = {m: {name: curve(rows, m) for name, rows in rows_of.items()} for m in curve_metrics}
    plot_curves(panels, figure)
    lines += [f"\n![curves]({figure.name})\n"]
    runs_list = [f"- `{name}`: " + ", ".join(f"{r.path.name} ({r.epochs_done} epochs)" for r in runs)
                 for name, runs in groups.items()]
    lines += ["\nRuns:\n\n", "\n".join(runs_list), "\n"]
    text = "".join(lines)
    (out / f"{prefix}summary.md").write_text(text)
    write_json(out / f"{prefix}summary.json", {"title": title, "budget": list(budget), "reference": reference,
                                              "table": table_json(table)})
    return text
