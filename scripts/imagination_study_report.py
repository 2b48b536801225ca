"""The imagination study's report (IMAGINE's headline result): CGH against no imagination, from the finished trials.

    python scripts/imagination_study_report.py --runs ~/runs/imagination_kinematic
    python scripts/imagination_study_report.py --runs ~/runs/imagination_kinematic --no-adaptation

Aggregates the finished trials of the run directories (--runs) and of the report's own ``trials/`` (stored copies
from earlier reports, perhaps on another machine): a trial finished in its run directory is taken from there, else
from its stored copy. Writes into --report (docs/evaluation.md, Imagination study report):

- ``summary.md`` / ``summary.json``: the sweep summary (``write_sweep_report``, reference ``never``) of the finished
  trials only, plus ``targets`` (the study's bars, each with its value and pass / fail / n/a), ``power`` (the
  smallest SR-test gain the bar's t-test finds with 80 % power at the spread so far, and the seeds the bar's gain
  needs), ``adaptation`` (water vs food brought to the plant on the Grow-plant test goals, mean ± s.e.m. per
  condition) and ``trials`` (which trials are finished, in progress or not started: only finished ones are
  aggregated);
- ``sr_by_type.png``: SR train, SR test and SR per generalisation type over episodes, mean ± s.e.m. per condition,
  the imagination onset dashed (the paper's Figure 2);
- ``practice.png`` and ``practice`` in summary.json: the train SR and its predicates against the episodes that
  targeted a train goal, and the treatment's last value against the reference's at that matched count, seed by
  seed (``imagine_phys.experiments.practice``): whether imagination costs train SR only through lost practice;
- ``adaptation/<trial>.json``: each finished trial's probe (``probes.adaptation``), reused on reruns while its
  epochs, episodes per goal and seed are unchanged;
- ``final_evaluation/<trial>.json``: each finished trial's final checkpoint evaluated with ``--final-episodes``
  greedy episodes per goal (``probes.final_evaluation``), cached the same way; the targets are judged on it;
- ``trials/<trial>/``: each finished run directory's config.json, metrics.jsonl and sweep_trial.json (never its
  checkpoint), so the committed report can be re-aggregated without the run directories and a sweep given
  ``results`` = this directory skips these trials. A stored trial has no checkpoint: its adaptation and final
  evaluation come from the caches above (a trial with neither cache nor checkpoint is left out of them, warned);
- ``sweep.json``: a copy of the sweep's own (its spec and the engine it last ran on), for the summary's budget line.

Prints the conditions' final values, the adaptation and the targets; exits 0 whatever the targets say (2 for a sweep
spec that cannot be read or a stored copy of another config).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from imagine_phys.experiments import probes
from imagine_phys.experiments.aggregate import (
    condition_table,
    curve,
    detectable_difference,
    paired,
    pooled_std,
    seeds_needed,
    summarize,
    welch,
)
from imagine_phys.experiments.practice import (
    TRAIN_GOAL_EPISODES,
    TRAIN_PRACTICE_METRICS,
    MatchedPractice,
    matched_practice,
    with_train_goal_episodes,
)
from imagine_phys.experiments.reports import LABELS, SR_METRICS, markdown_table, plot_curves, write_json
from imagine_phys.experiments.runs import RunRecord, load_run
from imagine_phys.experiments.sweep_report import write_sweep_report
from imagine_phys.experiments.sweep_spec import (
    STORED_FILES,
    SweepError,
    SweepSpec,
    Trial,
    TrialState,
    finished_dir,
    load_spec,
    trial_state,
)
from imagine_phys.training.loop_config import NO_IMAGINATION
from imagine_phys.training.run_dir import CHECKPOINT_FILE, atomic_write_bytes

logger = logging.getLogger("imagination_study_report")

SWEEP = Path("configs/sweeps/imagination_kinematic.toml")
REPORT = Path("docs/results/imagination_study/kinematic")
REFERENCE, TREATMENT = "never", "cgh"
#: The study's bars: SR train of CGH, its SR-test gain over no imagination (and Welch's p), its type-5 SR.
SR_TRAIN_MIN, SR_TEST_GAIN_MIN, P_MAX, TYPE5_MIN = 0.9, 0.10, 0.05, 0.5
#: The SR-train bar per backend: the physics study's is 0.85 (contacts make Grasp and Grow harder); default 0.9.
SR_TRAIN_MIN_BY_BACKEND = {"kinematic": SR_TRAIN_MIN, "physics": 0.85}
#: The power the planning figures of ``power_block`` ask of the SR-test bar's t-test.
POWER = 0.8
#: Slack on the ``≥`` bars, so that e.g. 0.6 - 0.5 (0.0999…) meets a gain of 0.10.
EPS = 1e-9
FIGURE = "sr_by_type.png"
ADAPTATION_DIR = "adaptation"
FINAL_DIR = "final_evaluation"
#: Per-trial adaptation keys aggregated per condition; ``water_minus_food`` is what the water-preference target uses.
ADAPTATION_KEYS = ("water", "food", "water_minus_food", "sr_type5")
ADAPTATION_LABELS = {"water": "water touched", "food": "food touched", "water_minus_food": "water − food",
                     "sr_type5": "SR type 5 (probe)"}


# ---------------------------------------------------------------------------------------------- trials
@dataclass(frozen=True)
class TrialSplit:
    """The sweep's trials by state: only ``finished`` ones are aggregated."""

    finished: tuple[Trial, ...]
    in_progress: tuple[Trial, ...]
    not_started: tuple[Trial, ...]


def split_trials(spec: SweepSpec) -> TrialSplit:
    """Each trial's state as the sweep sees it (finished = marked finished with every epoch logged, in its run
    directory or its stored copy under the spec's ``results``)."""
    states = [(t, trial_state(t)) for t in spec.trials()]
    return TrialSplit(tuple(t for t, s in states if s is TrialState.DONE),
                      tuple(t for t, s in states if s is TrialState.PARTIAL),
                      tuple(t for t, s in states if s is TrialState.NEW))


def condition_trial(spec: SweepSpec, condition: str) -> Trial | None:
    """The first trial of ``condition`` (its config is the condition's: seeds differ only in the seed)."""
    return next((t for t in spec.trials() if t.condition == condition), None)


def imagination_onset(spec: SweepSpec, treatment: str = TREATMENT) -> float | None:
    """Episodes before ``treatment`` first imagines (``imagination_from_epoch`` × ``episodes_per_epoch``, the onset
    being 0-based); None without such an imagining condition."""
    trial = condition_trial(spec, treatment)
    if trial is None or trial.config.loop.imagination == NO_IMAGINATION:
        return None
    return float(trial.config.loop.imagination_from_epoch * trial.config.loop.episodes_per_epoch)


def store_trial(trial: Trial) -> None:
    """Copy a trial finished in its run directory into its stored copy (``STORED_FILES``: no checkpoint), replacing
    an older copy; a trial finished only in its stored copy is left as it is."""
    source = finished_dir(trial)
    if trial.stored is None or source is None or source == trial.stored:
        return
    for name in STORED_FILES:
        atomic_write_bytes(trial.stored / name, (source / name).read_bytes())


# ---------------------------------------------------------------------------------------------- adaptation
def probe_trial(run: RunRecord, cache_dir: Path, *, episodes_per_goal: int, seed: int,
                probe: Callable[..., dict[str, float]] | None = None) -> dict[str, float] | None:
    """``probe`` (default ``probes.adaptation``) of one finished run, cached in ``cache_dir/<run>.json`` (reused while
    the run's epochs, the episodes per goal and the seed match, so a rerun of the report probes only new trials, and
    a stored trial without checkpoint is still measured). None, warned, with neither a valid cache nor a
    checkpoint."""
    path = cache_dir / f"{run.path.name}.json"
    key = {"epochs": run.epochs_done, "episodes_per_goal": episodes_per_goal, "seed": seed}
    if path.exists():
        cached = json.loads(path.read_text())
        if all(cached.get(k) == v for k, v in key.items()):
            return {k: float(v) for k, v in cached["result"].items()}
    if not (run.path / CHECKPOINT_FILE).exists():
        logger.warning("%s: no %s and no cache for it in %s (%s), left out", run.path, CHECKPOINT_FILE, cache_dir,
                       ", ".join(f"{k} {v}" for k, v in key.items()))
        return None
    result = (probe or probes.adaptation)(run.path, episodes_per_goal=episodes_per_goal, seed=seed)
    write_json(path, {"trial": run.path.name, "condition": run.condition, **key, "result": result})
    return result


def final_results(runs: Sequence[RunRecord], cache_dir: Path, *, episodes_per_goal: int,
                  seed: int) -> list[tuple[RunRecord, dict[str, float]]]:
    """Each finished trial's final evaluation of its checkpoint with ``episodes_per_goal`` greedy episodes per goal
    (``probes.final_evaluation``, cached like the adaptation); trials with neither cache nor checkpoint are left
    out (warned)."""
    out = []
    for run in runs:
        result = probe_trial(run, cache_dir, episodes_per_goal=episodes_per_goal, seed=seed,
                             probe=probes.final_evaluation)
        if result is not None:
            out.append((run, result))
    return out


def final_values(results: Sequence[tuple[RunRecord, Mapping[str, float]]],
                 order: Sequence[str]) -> dict[str, dict[str, list[float]]]:
    """Per condition (in ``order``), each SR metric over its trials' final evaluations."""
    out: dict[str, dict[str, list[float]]] = {}
    for run, result in results:
        per_metric = out.setdefault(run.condition or run.path.name, {})
        for metric in SR_METRICS:
            per_metric.setdefault(metric, []).append(float(result[metric]))
    return {name: out[name] for name in order if name in out}


#: The metrics compared seed by seed (``paired_block``): the train SR and its three predicates (where a cost of
#: imagination lies), the test SR and the types imagination is meant to lift.
PAIRED_METRICS = ("sr_train", "sr_go", "sr_grasp", "sr_grow", "sr_test", "sr_type4", "sr_type5")


def paired_block(results: Sequence[tuple[RunRecord, Mapping[str, float]]], *, reference: str = REFERENCE,
                 treatment: str = TREATMENT) -> dict[str, Any]:
    """``treatment`` − ``reference`` seed by seed on the final evaluation, over the seeds finished in both: per
    metric the differences, their mean ± s.e.m., how many seeds are higher and a paired t-test. The two runs of a
    seed share every random draw until the onset (identical metrics until then), so seeds pair them; this is
    reported beside the study's Welch bar, not instead of it. A metric some evaluation lacks is left out."""
    by_seed: dict[str, dict[int, Mapping[str, float]]] = {reference: {}, treatment: {}}
    for run, result in results:
        if run.condition in by_seed:
            by_seed[run.condition][run.seed] = result
    seeds = sorted(set(by_seed[reference]) & set(by_seed[treatment]))
    tests = {}
    runs = [by_seed[c][s] for c in (reference, treatment) for s in seeds]
    for metric in (m for m in PAIRED_METRICS if all(m in result for result in runs)):
        a = [float(by_seed[treatment][s][metric]) for s in seeds]
        b = [float(by_seed[reference][s][metric]) for s in seeds]
        r = paired(a, b)
        tests[metric] = {"differences": [x - y for x, y in zip(a, b, strict=True)], "mean": r.mean_diff,
                         "sem": r.sem_diff, "higher": r.higher, "n": r.n,
                         "t": r.t if r.defined else None, "p": r.p if r.defined else None}
    return {"against": reference, "condition": treatment, "seeds": seeds, "tests": tests}


def paired_markdown(block: Mapping[str, Any]) -> str:
    seeds = block["seeds"]
    rows = []
    for metric, r in block["tests"].items():
        diffs = ", ".join(f"{d:+.2f}" for d in r["differences"])
        mean = "–" if not r["n"] else f"{r['mean']:+.3f}" + ("" if r["sem"] is None or not math.isfinite(r["sem"])
                                                            else f" ± {r['sem']:.3f}")
        p = "n/a" if r["p"] is None else ("p < 0.001" if r["p"] < 0.001 else f"p = {r['p']:.3f}")
        rows.append([LABELS.get(metric, metric), diffs or "–", mean, f"{r['higher']} of {r['n']}", p])
    return markdown_table([f"metric ({block['condition']} − {block['against']})",
                           f"per seed ({', '.join(map(str, seeds)) or 'none'})", "mean ± s.e.m.", "seeds higher",
                           "paired t-test"], rows)


def adaptation_values(results: Mapping[str, Sequence[Mapping[str, float]]]) -> dict[str, dict[str, list[float]]]:
    """Per condition, each key of ``ADAPTATION_KEYS`` over its trials (``water_minus_food`` derived per trial)."""
    return {name: {k: [float(r["water"] - r["food"]) if k == "water_minus_food" else float(r[k]) for r in rows]
                   for k in ADAPTATION_KEYS} for name, rows in results.items()}


def adaptation_block(values: Mapping[str, Mapping[str, Sequence[float]]], trials: Mapping[str, Sequence[str]], *,
                     episodes_per_goal: int, seed: int, reference: str = REFERENCE,
                     treatment: str = TREATMENT) -> dict[str, Any]:
    """``summary.json``'s ``adaptation``: per condition its trials and each key's values, mean and s.e.m.; Welch's
    test of ``treatment`` against ``reference`` per key."""
    conditions = {}
    for name, per_key in values.items():
        stats = {}
        for k in ADAPTATION_KEYS:
            s = summarize(per_key[k])
            stats[k] = {"values": list(per_key[k]), "mean": s.mean, "sem": s.sem, "n": s.n}
        conditions[name] = {"trials": list(trials.get(name, ())), **stats}
    tests = {}
    if reference in values and treatment in values:
        for k in ADAPTATION_KEYS:
            w = welch(values[treatment][k], values[reference][k])
            tests[k] = {"t": w.t, "p": w.p, "df": w.df}
    return {"measure": "fraction of greedy episodes on the Grow-plant test goals (type 5) in which water, and in "
                       "which food, touched the target; water − food per trial is the water preference",
            "episodes_per_goal": episodes_per_goal, "seed": seed, "conditions": conditions,
            "welch": {"against": reference, "condition": treatment, "tests": tests}}


# ---------------------------------------------------------------------------------------------- targets
@dataclass(frozen=True)
class Target:
    """One of the study's bars: what it asks, the measured value and whether it holds (None: not measurable yet,
    e.g. a condition with no finished trial or a Welch test with fewer than 2 runs a side)."""

    name: str
    description: str
    value: float | None
    passed: bool | None
    detail: str
    stats: dict[str, float | None] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        return "n/a" if self.passed is None else ("pass" if self.passed else "fail")


def sr_train_bar(spec: SweepSpec, treatment: str = TREATMENT) -> float:
    """The SR-train bar of the study: ``SR_TRAIN_MIN_BY_BACKEND`` of the backend ``treatment`` trains on."""
    trial = condition_trial(spec, treatment)
    return SR_TRAIN_MIN if trial is None else SR_TRAIN_MIN_BY_BACKEND.get(trial.config.loop.backend, SR_TRAIN_MIN)


def evaluate_targets(values: Mapping[str, Mapping[str, Sequence[float]]],
                     adaptation: Mapping[str, Mapping[str, Sequence[float]]], *, reference: str = REFERENCE,
                     treatment: str = TREATMENT, sr_train_min: float = SR_TRAIN_MIN) -> list[Target]:
    """The study's four bars from per-seed final values (condition → metric → values) and per-trial adaptation
    (condition → ``ADAPTATION_KEYS`` → values); ``sr_train_min`` is the SR-train bar (``sr_train_bar``)."""

    def final(name: str, metric: str) -> list[float]:
        return list(values.get(name, {}).get(metric, []))

    targets = []
    sr_train = summarize(final(treatment, "sr_train"))
    targets.append(Target(
        "sr_train", f"{treatment} SR train ≥ {sr_train_min:g}", sr_train.mean if sr_train.n else None,
        None if sr_train.n == 0 else sr_train.mean >= sr_train_min - EPS,
        f"{treatment} {sr_train.format(sem=True)} (± s.e.m., n = {sr_train.n})"))

    a, b = final(treatment, "sr_test"), final(reference, "sr_test")
    sa, sb = summarize(a), summarize(b)
    test = welch(a, b)
    gain = sa.mean - sb.mean if sa.n and sb.n else None
    if gain is None:
        passed = None
    elif gain < SR_TEST_GAIN_MIN - EPS:
        passed = False  # too small whatever the test says
    else:
        passed = test.p < P_MAX if test.defined else None
    targets.append(Target(
        "sr_test_gain", f"SR test({treatment}) − SR test({reference}) ≥ {SR_TEST_GAIN_MIN:.2f} with Welch p < {P_MAX} "
                        "(two-sided, unequal variances)", gain, passed,
        f"Δ = {_signed(gain)} ({treatment} {sa.format(sem=True)} vs {reference} {sb.format(sem=True)}, ± s.e.m.), "
        f"Welch {test.format()}"
        + (f", t = {test.t:.2f}, df = {test.df:.1f}" if test.defined else f" (n = {test.n_a} / {test.n_b})"),
        {"p": test.p if test.defined else None, "t": test.t if test.defined else None,
         "df": test.df if test.defined else None}))

    type5 = summarize(final(treatment, "sr_type5"))
    targets.append(Target(
        "sr_type5", f"{treatment} type-5 SR > {TYPE5_MIN}", type5.mean if type5.n else None,
        None if type5.n == 0 else type5.mean > TYPE5_MIN,
        f"{treatment} {type5.format(sem=True)} (± s.e.m., n = {type5.n}); {TYPE5_MIN} is food-or-water guessing"))

    pa = list(adaptation.get(treatment, {}).get("water_minus_food", []))
    pb = list(adaptation.get(reference, {}).get("water_minus_food", []))
    ta, tb = summarize(pa), summarize(pb)
    shift = ta.mean - tb.mean if ta.n and tb.n else None
    test = welch(pa, pb)
    targets.append(Target(
        "water_preference", f"water chosen over food more often with {treatment} than with {reference} on Grow-plant "
                            "test goals: mean (water − food) fraction per trial higher", shift,
        None if shift is None else shift > 0,
        f"water − food: {treatment} {ta.format(sem=True)} vs {reference} {tb.format(sem=True)} (± s.e.m.), "
        f"Δ = {_signed(shift)}; Welch {test.format()} (reported, not part of the bar)",
        {"p": test.p if test.defined else None}))
    return targets


def power_block(values: Mapping[str, Mapping[str, Sequence[float]]], *, seeds: int, reference: str = REFERENCE,
                treatment: str = TREATMENT) -> dict[str, Any] | None:
    """How many seeds the SR-test bar needs at the spread seen so far: from the two conditions' pooled standard
    deviation of SR test, the smallest true gain a two-sided t-test at ``P_MAX`` finds with ``POWER`` at the seeds
    finished per condition and at the sweep's ``seeds``, and the seeds per condition the bar's gain needs. A planning
    figure beside the bar, not part of it; None while a condition has fewer than 2 finished seeds or no spread."""
    a = list(values.get(treatment, {}).get("sr_test", []))
    b = list(values.get(reference, {}).get("sr_test", []))
    std = pooled_std(a, b)
    if not (math.isfinite(std) and std > 0):
        return None
    n_a, n_b = summarize(a).n, summarize(b).n
    counts = sorted({k for k in (min(n_a, n_b), seeds) if k >= 2})
    return {"metric": "sr_test", "pooled_std": std, "n": {treatment: n_a, reference: n_b}, "power": POWER,
            "alpha": P_MAX, "detectable_gain": {str(k): detectable_difference(std, k, power=POWER, alpha=P_MAX)
                                                for k in counts},
            "bar": SR_TEST_GAIN_MIN,
            "seeds_for_bar": seeds_needed(SR_TEST_GAIN_MIN, std, power=POWER, alpha=P_MAX)}


def power_markdown(block: Mapping[str, Any]) -> str:
    gains = " and ".join(f"{gain:.2f} at {k} seeds per condition" for k, gain in block["detectable_gain"].items())
    n = " and ".join(str(v) for v in block["n"].values())
    return (f"At the SR-test spread so far (pooled standard deviation {block['pooled_std']:.3f} over {n} seeds), a "
            f"two-sided t-test at p < {block['alpha']} has {block['power']:.0%} power for a true gain of {gains}; "
            f"the bar's gain of {block['bar']:.2f} needs {block['seeds_for_bar']} seeds per condition "
            "(`power` in summary.json; a planning figure, not part of the bar).\n")


def _signed(value: float | None) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:+.3f}"


def targets_json(targets: Sequence[Target]) -> dict[str, Any]:
    return {t.name: {"description": t.description, "value": t.value, "passed": t.passed, "verdict": t.verdict,
                     "detail": t.detail, **t.stats} for t in targets}


def targets_markdown(targets: Sequence[Target]) -> str:
    rows = [[t.description, "–" if t.value is None else f"{t.value:.3f}", t.verdict, t.detail] for t in targets]
    return markdown_table(["target", "value", "verdict", "detail"], rows)


def adaptation_markdown(values: Mapping[str, Mapping[str, Sequence[float]]]) -> str:
    rows = [[name, str(len(v["water"])), *(summarize(v[k]).format(sem=True) for k in ADAPTATION_KEYS)]
            for name, v in values.items()]
    return markdown_table(["condition", "n", *(ADAPTATION_LABELS[k] for k in ADAPTATION_KEYS)], rows)


# ---------------------------------------------------------------------------------------------- report
def plot_sr_by_type(rows_of: Mapping[str, Sequence[Sequence[Mapping[str, Any]]]], path: Path,
                    onset: float | None) -> Path:
    """SR train, SR test and SR per type over episodes, mean ± s.e.m. per condition, the onset dashed."""
    order = ("sr_train", "sr_test", *(m for m in SR_METRICS if m.startswith("sr_type")))
    panels = {m: {name: curve(rows, m) for name, rows in rows_of.items()} for m in order}
    marks = {f"imagination onset ({onset:,.0f} episodes)": onset} if onset is not None else None
    return plot_curves(panels, path, columns=4, band="sem", marks=marks)


#: The figure of the train SR against train-goal practice.
PRACTICE_FIGURE = "practice.png"


def imagined_probability(spec: SweepSpec, treatment: str = TREATMENT) -> float:
    """``imagined_goal_probability`` of ``treatment``'s trials (0 without such an imagining condition)."""
    trial = condition_trial(spec, treatment)
    if trial is None or trial.config.loop.imagination == NO_IMAGINATION:
        return 0.0
    return float(trial.config.loop.imagined_goal_probability)


def practice_block(runs: Sequence[RunRecord], *, onset: float | None, probability: float,
                   reference: str = REFERENCE, treatment: str = TREATMENT) -> list[MatchedPractice]:
    """The treatment's last train SRs against the reference's at matched train-goal practice, seed by seed."""
    rows = {name: {r.seed: r.rows for r in runs if r.condition == name} for name in (reference, treatment)}
    return matched_practice(rows[reference], rows[treatment], onset=onset, imagined_probability=probability)


def practice_markdown(block: Sequence[MatchedPractice], *, reference: str = REFERENCE, treatment: str = TREATMENT,
                      eval_episodes: int = 1) -> str:
    first = block[0]
    episodes = f"{eval_episodes} episode{'s' if eval_episodes != 1 else ''} per goal"
    rows = []
    for m in block:
        test = m.matched_test
        p = "n/a" if not test.defined else ("p < 0.001" if test.p < 0.001 else f"p = {test.p:.3f}")
        rows.append([LABELS.get(m.metric, m.metric), summarize(m.treatment).format(sem=True),
                     summarize(m.reference_same).format(sem=True), summarize(m.reference_matched).format(sem=True),
                     ", ".join(f"{d:+.2f}" for d in m.gap_matched), p])
    return (f"From the onset `{treatment}` targets imagined goals, so by its last epoch ({first.episodes:,.0f} "
            f"episodes) about {first.matched_episodes:,.0f} of its episodes targeted a train goal. If imagination "
            "costs train SR only through that lost practice, its train SR equals the reference's at "
            f"{first.matched_episodes:,.0f} episodes; the test rows say what imagination adds at equal train-goal "
            "practice, with more episodes of experience behind it (not the bar, which compares equal episodes). "
            f"Per-epoch greedy evaluations ({episodes}), mean ± "
            f"s.e.m. over seeds {', '.join(map(str, first.seeds))}; the last columns pair the seeds (`practice` in "
            f"summary.json, [{PRACTICE_FIGURE}]({PRACTICE_FIGURE})).\n\n"
            + markdown_table(["metric", f"{treatment}, last epoch", f"{reference}, same episodes",
                              f"{reference}, same train-goal episodes", "per seed (matched gap)",
                              "paired t-test (matched)"], rows))


def plot_practice(rows_of: Mapping[str, Sequence[Sequence[Mapping[str, Any]]]], path: Path, *,
                  onset: float | None, probability: float, reference: str = REFERENCE) -> Path:
    """The train SR and its predicates against the episodes that targeted a train goal, mean ± s.e.m. per
    condition (the reference targets them in every episode)."""
    practised = {name: [with_train_goal_episodes(rows, onset=None if name == reference else onset,
                                                 imagined_probability=probability) for rows in runs]
                 for name, runs in rows_of.items()}
    panels = {m: {name: curve(runs, m, x_key=TRAIN_GOAL_EPISODES) for name, runs in practised.items()}
              for m in TRAIN_PRACTICE_METRICS}
    return plot_curves(panels, path, x_label="episodes that targeted a train goal", columns=4, band="sem")


def final_markdown(final: Mapping[str, Mapping[str, Sequence[float]]]) -> str:
    rows = [[name, str(len(per["sr_test"])), *(summarize(per[m]).format(sem=True) for m in SR_METRICS)]
            for name, per in final.items()]
    return markdown_table(["condition", "n", *(LABELS.get(m, m) for m in SR_METRICS)], rows)


def build_report(spec: SweepSpec, report: Path, *, adaptation: bool = True, episodes_per_goal: int = 5,
                 probe_seed: int = 0, reference: str = REFERENCE, treatment: str = TREATMENT,
                 final_episodes: int = 5, sr_train_min: float | None = None) -> dict[str, Any]:
    """Write the study's report into ``report`` (see the module docstring); returns ``summary.json``'s data. The
    spec's ``results`` is ``report`` here: its ``trials/`` is read and written. ``sr_train_min``: the SR-train bar
    (default: the backend's, ``sr_train_bar``)."""
    spec = replace(spec, results=report)
    split = split_trials(spec)
    sources = {t.name: finished_dir(t) or t.run_dir for t in split.finished}
    stored = [t.name for t in split.finished if sources[t.name] != t.run_dir]
    for trial in split.finished:
        store_trial(trial)
    runs = [load_run(sources[t.name]) for t in split.finished]
    text = write_sweep_report(spec, report, runs=runs, reference=reference)
    order = [c.name for c in spec.conditions]
    rows_of = {name: [r.rows for r in runs if r.condition == name] for name in order}
    rows_of = {name: rows for name, rows in rows_of.items() if rows}
    values = {row.condition: row.values for row in condition_table(rows_of, SR_METRICS)}

    results: dict[str, list[dict[str, float]]] = {}
    probed: dict[str, list[str]] = {}
    if adaptation:
        for run in runs:
            result = probe_trial(run, report / ADAPTATION_DIR, episodes_per_goal=episodes_per_goal, seed=probe_seed)
            if result is None:
                continue
            name = run.condition or run.path.name
            results.setdefault(name, []).append(result)
            probed.setdefault(name, []).append(run.path.name)
    adapt = adaptation_values({name: results[name] for name in order if name in results})
    evaluated = (final_results(runs, report / FINAL_DIR, episodes_per_goal=final_episodes, seed=probe_seed)
                 if final_episodes > 0 else [])
    final = final_values(evaluated, order)
    by_seed = paired_block(evaluated, reference=reference, treatment=treatment) if evaluated else None
    # the bars are judged on the final evaluation where there is one (more episodes per goal than each epoch's)
    judged = {name: final.get(name, v) for name, v in values.items()}
    bar = sr_train_bar(spec, treatment) if sr_train_min is None else sr_train_min
    targets = evaluate_targets(judged, adapt, reference=reference, treatment=treatment, sr_train_min=bar)
    power = power_block(judged, seeds=len(spec.seeds), reference=reference, treatment=treatment)
    onset = imagination_onset(spec, treatment)
    plot_sr_by_type(rows_of, report / FIGURE, onset)
    probability = imagined_probability(spec, treatment)
    practice = practice_block(runs, onset=onset, probability=probability, reference=reference, treatment=treatment)
    if practice:
        plot_practice({n: rows_of[n] for n in (reference, treatment) if n in rows_of}, report / PRACTICE_FIGURE,
                      onset=onset, probability=probability, reference=reference)

    lines = [text]
    if final:
        lines += [f"\n## Final evaluation\n\nEach finished trial's last checkpoint, {final_episodes} greedy episodes "
                  f"per train and test goal (seed {probe_seed}; `probes.final_evaluation`), mean ± s.e.m. over "
                  "trials; the targets below are judged on these values.\n\n", final_markdown(final)]
    lines += ["\n## Study targets\n\n", targets_markdown(targets)]
    if power is not None:
        lines += ["\n", power_markdown(power)]
    if by_seed is not None and by_seed["seeds"]:
        lines += ["\n## Seed by seed\n\nThe final evaluation's differences between the two runs of each seed "
                  "finished in both conditions (they share every random draw until the onset, so their metrics are "
                  "identical until then). Beside the Welch bar, not part of it.\n\n", paired_markdown(by_seed)]
    if practice:
        trial = condition_trial(spec, treatment)
        per_epoch = trial.config.loop.eval_episodes_per_goal if trial is not None else 1
        lines += ["\n## SR at matched practice\n\n", practice_markdown(practice, reference=reference,
                                                                       treatment=treatment, eval_episodes=per_epoch)]
    lines += ["\n## Behavioural adaptation\n\n"]
    if adapt:
        lines += ["Greedy episodes of each finished trial's checkpoint on the Grow-plant test goals with water and "
                  f"food present ({episodes_per_goal} per goal, seed {probe_seed}; `probes.adaptation`), mean ± "
                  "s.e.m. over trials:\n\n", adaptation_markdown(adapt)]
    else:
        lines += ["Not probed (no finished trial with a checkpoint or a cached probe, or `--no-adaptation`).\n"]
    onset_text = f"imagination onset at {onset:,.0f} episodes dashed" if onset is not None else "no onset"
    lines += [f"\n## SR by generalisation type\n\nMean ± s.e.m. over finished trials; {onset_text}.\n\n"
              f"![SR by type]({FIGURE})\n"]
    pending = [f"- `{t.name}`: in progress ({load_run(t.run_dir).epochs_done}/{t.config.loop.epochs} epochs)"
               for t in split.in_progress] + [f"- `{t.name}`: not started" for t in split.not_started]
    lines += ["\n## Trials not aggregated\n\n", "\n".join(pending) if pending else "None: every trial is finished.",
              "\n"]
    (report / "summary.md").write_text("".join(lines))

    data: dict[str, Any] = json.loads((report / "summary.json").read_text())
    data["targets"] = targets_json(targets)
    data["adaptation"] = adaptation_block(adapt, probed, episodes_per_goal=episodes_per_goal, seed=probe_seed,
                                          reference=reference, treatment=treatment)
    data["trials"] = {"finished": [t.name for t in split.finished], "in_progress": [t.name for t in split.in_progress],
                      "not_started": [t.name for t in split.not_started], "from_stored": stored}
    data["imagination_onset_episodes"] = onset
    if by_seed is not None:
        data["paired_by_seed"] = by_seed
    data["power"] = power
    data["practice"] = {"imagined_goal_probability": probability, "metrics": [m.to_json() for m in practice]}
    data["final_evaluation"] = {"episodes_per_goal": final_episodes, "seed": probe_seed,
                                "conditions": {name: {m: {"values": v, "mean": summarize(v).mean,
                                                          "sem": summarize(v).sem} for m, v in per.items()}
                                               for name, per in final.items()}}
    write_json(report / "summary.json", data)
    return data


def console_table(data: Mapping[str, Any]) -> str:
    """The conditions' final SRs (mean ± s.e.m. over finished trials), their adaptation, and the targets."""
    adapt = data["adaptation"]["conditions"]
    rows = []
    for row in data["table"]:
        v = row["values"]
        wmf = adapt.get(row["condition"], {}).get("water_minus_food", {}).get("values", [])
        rows.append([row["condition"], str(summarize(v["sr_test"]).n),
                     *(summarize(v[m]).format(sem=True) for m in ("sr_train", "sr_test", "sr_type5")),
                     summarize(wmf).format(sem=True)])
    table = markdown_table(["condition", "n", "SR train", "SR test", "type 5", "water − food"], rows)
    targets = "\n".join(f"{t['verdict']:>4}  {t['description']}: {t['detail']}" for t in data["targets"].values())
    by_seed = data.get("paired_by_seed")
    if by_seed and by_seed["seeds"]:
        r = by_seed["tests"]["sr_test"]
        p = "n/a" if r["p"] is None else f"{r['p']:.3f}"
        targets += (f"\nseed by seed: SR test {by_seed['condition']} − {by_seed['against']} "
                    f"{', '.join(f'{d:+.2f}' for d in r['differences'])} ({r['higher']} of {r['n']} higher; "
                    f"paired t-test p = {p})")
    power = data.get("power")
    if power:
        gains = ", ".join(f"{gain:.2f} at {k}" for k, gain in power["detectable_gain"].items())
        targets += (f"\npower: {power['power']:.0%} at p < {power['alpha']} for a true SR-test gain of {gains} seeds "
                    f"per condition; the bar's {power['bar']:.2f} needs {power['seeds_for_bar']} "
                    f"(pooled std {power['pooled_std']:.3f})")
    trials = data["trials"]
    stored = len(trials.get("from_stored", []))
    return (f"{table}(mean ± s.e.m. over finished trials: {len(trials['finished'])} finished"
            + (f" ({stored} from stored copies)" if stored else "")
            + f", {len(trials['in_progress'])} in progress, {len(trials['not_started'])} not started)\n\n{targets}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sweep", type=Path, default=SWEEP, help="the study's sweep spec (TOML)")
    parser.add_argument("--runs", type=Path, default=None, help="the sweep's run directories (default: the spec's out)")
    parser.add_argument("--report", type=Path, default=None,
                        help=f"where the report goes (default: the spec's results, else {REPORT})")
    parser.add_argument("--reference", default=REFERENCE, help="the condition without imagination")
    parser.add_argument("--treatment", default=TREATMENT, help="the imagining condition the targets are about")
    parser.add_argument("--no-adaptation", action="store_true", help="skip the Grow-plant probe (cached ones too)")
    parser.add_argument("--adaptation-episodes", type=int, default=5, help="episodes per Grow-plant test goal")
    parser.add_argument("--probe-seed", type=int, default=0, help="seed of the adaptation probe's scenes")
    parser.add_argument("--final-episodes", type=int, default=5,
                        help="greedy episodes per goal of the final evaluation the targets are judged on (0: judge "
                             "the last epoch's evaluation)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads for the probe")
    parser.add_argument("--sr-train-min", type=float, default=None,
                        help="the SR-train bar (default: 0.9 on kinematic, 0.85 on physics)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        spec = load_spec(args.sweep, out=args.runs)
    except (SweepError, OSError) as err:
        print(f"imagination_study_report: {err}", file=sys.stderr)
        return 2
    if args.report is None:
        args.report = spec.results if spec.results is not None else REPORT
    if not args.no_adaptation:
        import torch

        torch.set_num_threads(args.threads)
    try:
        data = build_report(spec, args.report, adaptation=not args.no_adaptation,
                            episodes_per_goal=args.adaptation_episodes, probe_seed=args.probe_seed,
                            reference=args.reference, treatment=args.treatment, final_episodes=args.final_episodes,
                            sr_train_min=args.sr_train_min)
    except SweepError as err:  # a stored copy of another config
        print(f"imagination_study_report: {err}", file=sys.stderr)
        return 2
    print(console_table(data))
    print(f"wrote {args.report}/summary.md, summary.json, {FIGURE}, trials/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
