"""The paper's tables and figures from whatever run directories exist: each function groups runs into conditions,
writes Markdown + JSON (mean ± std over seeds, Welch's t-tests where the paper gives them) and figures into ``out``,
and returns the Markdown. Checkpoint probes (reward F1, adaptation, t-SNE) load each run and cost evaluation time.

Conditions come from the sweep that trained a run when there is one (``sweep_trial.json``), else from the config
keys each table is about (e.g. ``ddpg.architecture``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from imagine_phys.experiments.aggregate import condition_table, curve, summarize, welch
from imagine_phys.experiments.reports import (
    markdown_table,
    plot_bars,
    plot_curves,
    pyplot,
    save_figure,
    summary_markdown,
    table_json,
    welch_markdown,
    write_json,
)
from imagine_phys.experiments.runs import RunRecord, by_condition, group_runs
from imagine_phys.experiments.tsne import tsne

Groups = Mapping[str, Sequence[RunRecord]]

#: The paper's Supplementary Tables 3 and 4, 10 seeds of 167 epochs of 600 episodes
#: (docs/evaluation.md, Reference results).
PAPER_ARCHITECTURE = {"MA": {"sr_train": "0.95 ± 0.05", "sr_test": "0.76 ± 0.10"},
                      "FA": {"sr_train": "0.40 ± 0.13", "sr_test": "0.16 ± 0.06"}}
PAPER_REWARD = {"MAR": {"train": "0.98 ± 0.02", "test": "0.64 ± 0.22"},
                "FAR": {"train": "0.60 ± 0.10", "test": "0.22 ± 0.05"}}
#: Paper, Supplementary Section 4: CGH imagines 136 goals, 56 of G_test: coverage 87.5 %, precision 45 %; low coverage
#: halves it.
PAPER_IMAGINATION = {"cgh": "coverage 0.875, precision 0.45", "low_coverage": "coverage 0.437, precision 0.45",
                     "oracle": "coverage 1.0, precision 1.0"}


def architecture_label(run: RunRecord) -> str:
    policy = str(run.value("ddpg.architecture")).upper()
    reward = str(run.value("reward_model.architecture")).upper()
    return policy if reward == "MAR" else f"{policy} + {reward}"


def imagination_label(run: RunRecord) -> str:
    method = str(run.value("loop.imagination"))
    return "none" if method == "none" else f"{method} from epoch {run.value('loop.imagination_from_epoch')}"


def grouped(
    runs: Sequence[RunRecord], label: Callable[[RunRecord], str], use_sweep: bool = True
) -> dict[str, list[RunRecord]]:
    return group_runs(runs, by_condition(label) if use_sweep else label)


def reference_first(groups: Groups, reference: str | None) -> dict[str, Sequence[RunRecord]]:
    """``groups`` with ``reference`` (if present) first, the others in their order."""
    if reference is None or reference not in groups:
        return dict(groups)
    return {reference: groups[reference], **{k: v for k, v in groups.items() if k != reference}}


def _no_imagination(groups: Groups) -> str | None:
    return next((k for k in groups if k == "none" or k.startswith("no")), next(iter(groups), None))


def _header(title: str, runs_of: Groups, what: str = "Final-epoch values") -> list[str]:
    epochs = sorted({r.epochs_done for runs in runs_of.values() for r in runs})
    episodes = sorted({int(r.rows[-1].get("episodes", 0)) for runs in runs_of.values() for r in runs})
    return [f"# {title}\n\n", f"Runs: {sum(len(v) for v in runs_of.values())} in {len(runs_of)} conditions; "
            f"epochs {epochs}, episodes per run {episodes}. {what}, mean ± sample std over seeds.\n\n"]


def architecture_table(groups: Groups, out: Path, *, reference: str | None = None,
                       probe: Callable[[RunRecord], Any] | None = None) -> str:
    """MA vs FA (docs/evaluation.md, Reference results): SR train / test, logged reward F1, optionally probed reward F1
    train / test."""
    ref = reference or ("MA" if "MA" in groups else next(iter(groups), None))
    groups = reference_first(groups, ref)
    rows_of = {k: [r.rows for r in v] for k, v in groups.items()}
    metrics = ("sr_train", "sr_test", "sr_type5", "reward_f1", "ic_test")
    table = condition_table(rows_of, metrics)
    text = _header("Architecture comparison (policy MA vs FA)", groups)
    text += [summary_markdown(table, metrics)]
    if ref and len(groups) > 1:
        text += [f"\nWelch's t-test against `{ref}` (paper: both p < 1e-10 at 10 seeds):\n\n",
                 welch_markdown(table, ref, ("sr_train", "sr_test"))]
    text += ["\nPaper (policy): ", "; ".join(f"{k} SR train {v['sr_train']}, SR test {v['sr_test']}"
                                               for k, v in PAPER_ARCHITECTURE.items()), ".\n"]
    probed: dict[str, dict[str, list[float]]] = {}
    if probe is not None:
        for name, runs in groups.items():
            results = [probe(r) for r in runs]
            probed[name] = {"train": [p.train for p in results], "test": [p.test for p in results]}
        prow = [[name, summarize(v["train"]).format(), summarize(v["test"]).format()] for name, v in probed.items()]
        text += ["\nReward F1 probed on each run's stored final states (oracle labels; see `probes.py`):\n\n",
                 markdown_table(["condition", "reward F1 train", "reward F1 test"], prow)]
    text += ["\nPaper (reward function, supervised): ", "; ".join(f"{k} F1 train {v['train']}, test {v['test']}"
                                                                  for k, v in PAPER_REWARD.items()), ".\n"]
    plot_bars(table, ("sr_train", "sr_test", "sr_type5", "reward_f1"), out / "architecture.png",
              title="policy architecture")
    text += ["\n![architecture](architecture.png)\n"]
    _write(out, "architecture", text, {"table": table, "probed_reward_f1": probed})
    return "".join(text)


def imagination_table(groups: Groups, out: Path, *, reference: str | None = None) -> str:
    """Imagination conditions (onset never / early / half-way; CGH vs variants): SR test per type, IC counts,
    imagination coverage and precision, Welch tests against the no-imagination condition, and curves."""
    ref = reference or _no_imagination(groups)
    groups = reference_first(groups, ref)
    rows_of = {k: [r.rows for r in v] for k, v in groups.items()}
    sr = ("sr_train", "sr_test", "sr_type1", "sr_type2", "sr_type3", "sr_type4", "sr_type5")
    counts = ("ic_train", "ic_test", "ic_extra", "imagined", "imagined_test", "imagination_coverage",
              "imagination_precision")
    table = condition_table(rows_of, (*sr, *counts))
    text = _header("Imagination conditions", groups)
    text += [summary_markdown(table, sr), "\n", summary_markdown(table, counts)]
    if ref and len(groups) > 1:
        text += [f"\nWelch's t-test against `{ref}`:\n\n",
                 welch_markdown(table, ref, ("sr_test", "sr_type5", "ic_test", "ic_extra"))]
    text += ["\nPaper (imagined-goal sets at convergence): ",
             "; ".join(f"{k}: {v}" for k, v in PAPER_IMAGINATION.items()),
             ". Imagination raises SR test and lifts type-5 SR above the 0.5 of zero-shot food-vs-water guessing; "
             "the no-imagination baseline keeps similar IC train and lower IC test / extra.\n"]
    panels = {m: {k: curve(v, m) for k, v in rows_of.items()} for m in ("sr_test", "sr_type5", "ic_test", "ic_extra")}
    plot_curves(panels, out / "imagination_curves.png", columns=2)
    text += ["\n![imagination](imagination_curves.png)\n"]
    _write(out, "imagination", text, {"table": table})
    return "".join(text)


def discovery_curves(groups: Groups, out: Path) -> str:
    """Goal discovery over training (supplement Fig. 5): |known ∩ G_train|, |imagined ∩ G_test|, other imagined."""
    groups = reference_first(groups, _no_imagination(groups))
    rows_of: dict[str, list[list[dict[str, Any]]]] = {}
    for name, runs in groups.items():
        rows_of[name] = [[{**r, "imagined_other": r.get("imagined", 0) - r.get("imagined_test", 0)} for r in run.rows]
                         for run in runs]
    metrics = ("known_train", "known", "imagined_test", "imagined_other")
    panels = {m: {k: curve(v, m) for k, v in rows_of.items()} for m in metrics}
    plot_curves(panels, out / "discovery_curves.png", columns=2)
    table = condition_table(rows_of, metrics)
    text = [*_header("Goal discovery", groups), summary_markdown(table, metrics),
            "\n![discovery](discovery_curves.png)\n"]
    _write(out, "discovery", text, {"table": table})
    return "".join(text)


def adaptation_table(groups: Groups, out: Path, probe: Callable[[RunRecord], dict[str, float]],
                     *, reference: str | None = None) -> str:
    """Behavioural adaptation (docs/evaluation.md, Behavioural adaptation): on Grow-plant test goals, how often water vs
    food touched the plant."""
    ref = reference or _no_imagination(groups)
    groups = reference_first(groups, ref)
    values: dict[str, dict[str, list[float]]] = {}
    for name, runs in groups.items():
        results = [probe(r) for r in runs]
        values[name] = {k: [res[k] for res in results] for k in ("water", "food", "sr_type5")}
    keys = ("water", "food", "sr_type5")
    rows = [[name, str(len(v["water"])), *(summarize(v[k]).format() for k in keys)] for name, v in values.items()]
    text = _header("Behavioural adaptation on Grow-plant goals", groups,
                   "Greedy episodes of each final checkpoint on the Grow-plant test goals with water and food present")
    text += [markdown_table(["condition", "n", "water touched", "food touched", "SR type 5"], rows)]
    if ref and len(values) > 1:
        trows = [[name, *(welch(v[k], values[ref][k]).format() for k in keys)] for name, v in values.items()
                 if name != ref]
        text += [f"\nWelch's t-test against `{ref}`:\n\n", markdown_table(["condition", *keys], trows)]
    text += ["\nPaper: without imagination agents bring food and water to plants alike (p ≈ 0.5 each); "
             "imagination with the internal reward shifts them to water.\n"]
    _write(out, "adaptation", text, {"values": values})
    return "".join(text)


def tsne_figure(groups: Groups, out: Path, embed: Callable[[RunRecord, Sequence[str]], np.ndarray],
                goals: Sequence[Mapping[str, str]], *, seed: int = 0) -> str:
    """t-SNE of the goal embeddings of the first run of each condition, coloured by predicate, test goals hollow."""
    plt = pyplot()
    names = list(groups)
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 4.6), squeeze=False)
    strings = [g["goal"] for g in goals]
    colours = {"Go": "tab:blue", "Grasp": "tab:orange", "Grow": "tab:green"}
    points = {}
    for ax, name in zip(axes.flat, names, strict=True):
        run = groups[name][0]
        y = tsne(embed(run, strings), seed=seed)
        points[name] = {"run": str(run.path), "xy": y.tolist()}
        for g, (px, py) in zip(goals, y, strict=True):
            c = colours.get(g["predicate"], "grey")
            ax.scatter(px, py, s=18, edgecolors=c, facecolors=c if g["set"] == "train" else "none", linewidths=1)
        ax.set_title(f"{name} ({run.path.name})")
        ax.set_xticks([])
        ax.set_yticks([])
    for label, c in colours.items():
        axes.flat[0].scatter([], [], c=c, label=label)
    axes.flat[0].scatter([], [], facecolors="none", edgecolors="black", label="test goal")
    axes.flat[0].legend(fontsize=8)
    save_figure(fig, out / "tsne.png")
    text = ["# t-SNE of goal embeddings\n\n", "Language-encoder embeddings of every train (filled) and test (hollow) "
            "goal, first run of each condition.\n\n![tsne](tsne.png)\n"]
    _write(out, "tsne", text, {"goals": list(goals), "points": points})
    return "".join(text)


def _write(out: Path, name: str, text: Sequence[str], data: Mapping[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.md").write_text("".join(text))
    plain = {k: (table_json(v) if k == "table" else v) for k, v in data.items()}
    write_json(out / f"{name}.json", plain)
