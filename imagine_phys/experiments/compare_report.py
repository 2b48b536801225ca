"""The backend comparison as ``report.md`` + ``comparison.json`` + figures (see :mod:`.compare` for the stages)."""

from __future__ import annotations

import os
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from imagine_phys.experiments.aggregate import ConditionRow, Summary, curve, final_value, summarize, welch
from imagine_phys.experiments.compare import (
    TYPES,
    Comparison,
    TransferMatrix,
    behaviour_table,
    learning_speed,
    milestones,
    sr_metrics,
    transfer_matrix,
)
from imagine_phys.experiments.reports import (
    LABELS,
    markdown_table,
    plot_bars,
    plot_curves,
    plot_matrix,
    write_json,
)

SR_COLUMNS = ("sr_train", "sr_test", *(f"sr_{t}" for t in TYPES), "sr_go", "sr_grasp", "sr_grow")
BEHAVIOUR = {
    "success": "success", "push_rate": "episodes with a push", "pushes_per_episode": "push steps / episode",
    "pushed_distance": "pushed distance / episode", "blocked_fraction": "blocked moves", "grasp_rate": "grasp rate",
    "time_to_grasp": "time to grasp (steps)", "grow_rate": "grow rate", "steps_to_grow": "steps to grow",
}
TRAINING = ("episodes_per_hour", "collect_seconds", "update_seconds", "reward_seconds")


def _pair(a: str, b: str) -> str:
    return f"{a} → {b}"


def write_comparison_report(comparison: Comparison, out: Path, *, command: str = "") -> Path:
    """Write the report and its figures into ``out``; returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    spec, cells, backends = comparison.spec, comparison.cells, comparison.spec.backends
    matrix = transfer_matrix(cells, backends)
    if spec.studies:
        studies = " and ".join(f"`{path}` (runs in `{runs}`)" for path, runs in spec.studies)
        trained = (f"- trained runs: the finished `{spec.condition}` trials of {studies}, seeds "
                   f"{sorted(spec_seeds(cells))}; nothing trained here\n")
    else:
        trained = (f"- preset `{spec.preset}` with overrides `{dict(spec.overrides)}`, seeds {list(spec.seeds)}, "
                   f"{spec.cpus_per_trial:g} CPU (torch thread) per training run\n")
    text = ["# Kinematic vs physics backend\n\n", "Budget and settings:\n\n", trained,
            f"- evaluation: {spec.eval_episodes_per_goal} greedy episodes per train and test goal on each backend "
            f"(seed {spec.eval_seed}); behaviour: {spec.behaviour_episodes_per_goal} episode per goal\n",
            f"- machine: {os.cpu_count()} CPUs ({platform.processor() or platform.machine()}), shared with other "
            "jobs: timings are indicative\n"]
    if command:
        text += [f"- command: `{command}`\n"]
    text += ["\nRows read *trained on → evaluated on*; values are mean ± sample std over seeds.\n\n",
             "## Summary\n\n", _summary(comparison, matrix),
             "\n## Transfer matrix: success rates\n\n", _sr_table(matrix, backends)]
    for metric in ("sr_train", "sr_test"):
        mean, std = matrix.arrays(metric)
        plot_matrix(mean, std, [f"trained on {b}" for b in backends], [f"eval on {b}" for b in backends],
                    out / f"transfer_{metric}.png", title=LABELS[metric])
    text += ["\n![SR train](transfer_sr_train.png) ![SR test](transfer_sr_test.png)\n\n",
             _welch_section(cells, backends), _goal_gaps_section(cells, backends)]
    text += ["\n## Behaviour\n\n", "Greedy episodes on every train and test goal. A *push* is a step in which an "
             "object that is not held moves (impossible on the kinematic backend, where the agent passes through "
             "objects); a *blocked move* is a step whose commanded displacement (> 0.02, clipped to the arena) the "
             "agent covered less than half of; *time to grasp* is the first step holding an object, over episodes "
             "that grasp; *steps to grow* is the first step in which an object grows, over episodes in which one "
             "does.\n\n"]
    for group in ("all", "Grasp", "Grow"):
        text += [f"**{group} goals**\n\n", _behaviour_md(behaviour_table(cells, group), backends), "\n"]
    rows = [ConditionRow(_pair(*p), s, {}) for p, s in behaviour_table(cells, "all").items()]
    plot_bars(rows, ["push_rate", "blocked_fraction", "grasp_rate", "success"], out / "behaviour.png",
              title="behaviour (all goals)", labels=BEHAVIOUR)
    text += ["![behaviour](behaviour.png)\n\n", "## Speed\n\n", _speed_md(comparison), "\n"]
    panels = {m: {b: curve(comparison.training[b], m) for b in backends}
              for m in ("sr_train", "sr_test", "reward_f1", "known_train", "ic_train", "ic_test")}
    plot_curves(panels, out / "training_curves.png")
    text += ["## Training curves\n\n", "Per backend, mean ± std over seeds against training episodes.\n\n",
             "![training curves](training_curves.png)\n"]
    speed = learning_speed(comparison.training)
    text += ["\n## Learning speed\n\n", learning_speed_markdown(speed, backends)]
    report = out / "report.md"
    report.write_text("".join(text))
    write_json(out / "comparison.json", {**comparison.to_json(), "learning_speed_episodes": speed})
    return report


def learning_speed_markdown(speed: dict[str, dict[str, list[float]]], backends: Sequence[str]) -> str:
    """When each backend's runs first reached each milestone, from the per-epoch metrics: mean ± std over the runs
    that reached it, how many did, and (for two backends) Welch's test over those runs."""
    if not any(any(v for v in per.values()) for per in speed.values()):
        return "No training metrics.\n"
    rows = []
    for m in milestones():
        per_backend = [speed.get(b, {}).get(m.key, []) for b in backends]
        row = [m.label]
        for values in per_backend:
            reached = summarize(values)  # NaN (never reached) is dropped, so n counts the runs that got there
            if reached.n == 0:
                row.append(f"never (0/{len(values)})")
                continue
            mean = reached.format(0) if reached.n > 1 else f"{reached.mean:.0f}"
            row.append(f"{mean} ({reached.n}/{len(values)})")
        if len(backends) == 2:
            row.append(welch(*per_backend).format())
        rows.append(row)
    header = ["milestone", *(f"episodes, trained on {b} (runs reaching it)" for b in backends)]
    header += ["Welch"] if len(backends) == 2 else []
    return ("Training episodes until a run's per-epoch log first reaches each milestone, mean ± std over the runs "
            "that reach it (runs that never do are left out of the mean and counted beside it). The SRs are the "
            "per-epoch greedy evaluations (one episode per goal), so a noisy curve reaches a threshold a little "
            "early; the reward's F1 is its held-out validation F1 at its last update.\n\n"
            + markdown_table(header, rows))


def _sr_table(matrix: TransferMatrix, backends: Sequence[str]) -> str:
    header = ["trained → eval", *(LABELS.get(c, c) for c in SR_COLUMNS)]
    rows = []
    for a in backends:
        for b in backends:
            rows.append([_pair(a, b), *(_cell(matrix.summaries.get(c, {}).get((a, b))) for c in SR_COLUMNS)])
    return markdown_table(header, rows)


def _cell(summary: Summary | None, digits: int = 2) -> str:
    return "–" if summary is None else summary.format(digits)


def _welch_section(cells: Sequence[dict[str, Any]], backends: Sequence[str]) -> str:
    """Welch tests: on each evaluation backend, policies trained on the two backends; for each training backend,
    its policies on their own backend vs the other."""
    values: dict[tuple[str, str], list[dict[str, float]]] = {}
    for cell in cells:
        values.setdefault((cell["train_backend"], cell["eval_backend"]), []).append(sr_metrics(cell))
    if len(backends) != 2:
        return ""
    a, b = backends
    comparisons = [(f"on {e}: trained on {a} vs {b}", (a, e), (b, e)) for e in backends]
    comparisons += [(f"trained on {t}: eval on {t} vs other", (t, t), (t, b if t == a else a)) for t in backends]
    rows = []
    for label, x, y in comparisons:
        row = [label]
        for metric in ("sr_train", "sr_test", "sr_type5"):
            test = welch([v[metric] for v in values.get(x, [])], [v[metric] for v in values.get(y, [])])
            row.append(test.format() if not test.defined else f"t = {test.t:.2f}, {test.format()}")
        rows.append(row)
    seeds = len(spec_seeds(cells))
    caution = (f" With {seeds} seeds per cell these tests have little power and, over {3 * len(rows)} tests, an "
               "isolated p < 0.05 is expected by chance." if seeds < 5 else "")
    return (f"Welch's t-test (two-sided, unequal variances; n = seeds per cell).{caution}\n\n"
            + markdown_table(["comparison", "SR train", "SR test", "type 5"], rows))


def goal_gaps(cells: Sequence[dict[str, Any]], backends: Sequence[str], top: int = 8
              ) -> list[tuple[str, str, float, float]]:
    """Goals whose SR differs most between each backend's own agents (trained and evaluated on it), mean over seeds:
    ``(goal, kind, SR on backends[0], SR on backends[1])``, the ``top`` largest gaps each way."""
    from grammar.split import make_split

    if len(backends) != 2:
        return []
    per_goal: dict[str, dict[str, list[float]]] = {}
    for cell in cells:
        if cell["train_backend"] == cell["eval_backend"] and "sr_per_goal" in cell["eval"]:
            for goal, value in cell["eval"]["sr_per_goal"].items():
                per_goal.setdefault(cell["train_backend"], {}).setdefault(goal, []).append(value)
    a, b = backends
    if a not in per_goal or b not in per_goal:
        return []
    split = make_split()
    means = [(g, split.type_of(g) or "train", float(np.mean(per_goal[a][g])), float(np.mean(per_goal[b][g])))
             for g in per_goal[a] if g in per_goal[b]]
    means.sort(key=lambda row: row[2] - row[3])
    worse_on_a = [r for r in means[:top] if r[2] < r[3]]
    worse_on_b = [r for r in means[::-1][:top] if r[2] > r[3]]
    return worse_on_b + worse_on_a


def _goal_gaps_section(cells: Sequence[dict[str, Any]], backends: Sequence[str]) -> str:
    rows = goal_gaps(cells, backends)
    if not rows:
        return ""
    a, b = backends
    body = markdown_table(["goal", "kind", f"SR {a} → {a}", f"SR {b} → {b}", "gap"],
                          [[g, k, f"{x:.2f}", f"{y:.2f}", f"{x - y:+.2f}"] for g, k, x, y in rows])
    return (f"\n## Where each backend's agent fails\n\nPer goal, the SR of agents trained and evaluated on {a} against "
            f"those trained and evaluated on {b} (mean over seeds): the goals with the largest gaps, first those "
            f"{b}'s agents miss, then those {a}'s miss.\n\n" + body)


def spec_seeds(cells: Sequence[dict[str, Any]]) -> set[int]:
    return {int(c["seed"]) for c in cells}


def _summary(comparison: Comparison, matrix: TransferMatrix) -> str:
    """Facts read off the tables below: transfer gaps, push rates, speed ratio."""
    backends = comparison.spec.backends
    lines = []
    if len(backends) == 2:
        for own, other in (backends, backends[::-1]):
            gaps = []
            for metric in ("sr_train", "sr_test"):
                a = matrix.summaries.get(metric, {}).get((own, own))
                b = matrix.summaries.get(metric, {}).get((own, other))
                if a is not None and b is not None:
                    gaps.append(f"{LABELS[metric]} {a.mean:.2f} on {own} vs {b.mean:.2f} on {other}")
            if gaps:
                lines.append(f"- Policies trained on **{own}**: " + "; ".join(gaps) + ".")
    table = behaviour_table(comparison.cells, "all")
    for evaluated in backends:
        cells = [table[(trained, evaluated)] for trained in backends if (trained, evaluated) in table]
        rates = [cell["push_rate"].mean for cell in cells]
        blocked = [cell["blocked_fraction"].mean for cell in cells]
        if rates:
            lines.append(f"- Evaluated on **{evaluated}**: {min(rates):.0%}–{max(rates):.0%} of episodes push an "
                         f"object, {min(blocked):.0%}–{max(blocked):.0%} of moves are blocked.")
    finals = {b: {m: summarize([final_value(rows, m) for rows in runs]) for m in ("known_train", "ic_train", "ic_test")}
              for b, runs in comparison.training.items() if runs}
    if finals:
        parts = [f"{b}: known ∩ G_train {f['known_train'].format(0)}, IC train {f['ic_train'].format(0)}, "
                 f"IC test {f['ic_test'].format(0)}" for b, f in finals.items()]
        lines.append("- At the end of training (last epoch): " + "; ".join(parts) + ".")
    speed = comparison.speed
    if "kinematic" in speed and "physics" in speed:
        lines.append(f"- The physics env steps {speed['physics'] / speed['kinematic']:.2f}× as fast as the kinematic "
                     "one, but collection is a small part of training: policy and reward updates dominate (Speed).")
    return "\n".join(lines) + "\n" if lines else "No cells.\n"


def _behaviour_md(table: dict[tuple[str, str], dict[str, Summary]], backends: Sequence[str]) -> str:
    header = ["trained → eval", *BEHAVIOUR.values()]
    rows = [[_pair(a, b), *(_cell(table.get((a, b), {}).get(k)) for k in BEHAVIOUR)]
            for a in backends for b in backends if (a, b) in table]
    return markdown_table(header, rows)


def _speed_md(comparison: Comparison) -> str:
    spec = comparison.spec
    base = comparison.speed.get("kinematic")
    lines = []
    if comparison.speed:
        rows = [[b, f"{r:,.0f}", f"{r / base:.2f}" if base else "–"] for b, r in comparison.speed.items()]
        lines.append(f"Env-steps/s of the vector env, {spec.speed_arenas} arenas, uniform random actions (resets "
                     "included), best of 3, measured back to back in one process:\n\n")
        lines.append(markdown_table(["backend", "env-steps/s", "vs kinematic"], rows))
    if any(comparison.training.values()):
        lines.append("\nTraining throughput logged per epoch (mean over epochs of each run, then mean ± std over "
                     "seeds; concurrent runs share the machine):\n\n")
        rows = []
        for b, runs in comparison.training.items():
            means = {k: [sum(r[k] for r in run) / len(run) for run in runs if run] for k in TRAINING}
            rows.append([b, *(_fmt(means[k]) for k in TRAINING)])
        lines.append(markdown_table(["backend", "episodes / hour", "collect s / epoch", "update s / epoch",
                                     "reward s / epoch"], rows))
    return "".join(lines)


def _fmt(values: list[float]) -> str:
    s = summarize(values)
    return s.format(0) if s.mean >= 100 else s.format(1)
