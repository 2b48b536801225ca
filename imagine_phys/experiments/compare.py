"""Kinematic vs physics: the same agent config and seeds trained on each backend, every policy evaluated on both.

Stages (each resumable: training is a sweep with one condition per backend; evaluations are cached as JSON):

1. **train** ``out/<backend>-s<seed>`` for every backend × seed (Ray Tune or sequential, see :mod:`.sweep`);
2. **transfer**: each trained policy evaluated on every backend (SR train/test, per generalization type and
   predicate) — the 2 × 2 transfer matrix — plus its behaviour there (:mod:`.behaviour`), cached in
   ``out/eval/<run>-on-<backend>.json``;
3. **speed**: env-steps/s of both backends under random actions, measured in the same process, next to the training
   throughput (episodes per hour) logged by the runs.

With ``CompareSpec.studies`` the trained runs are instead one condition's finished trials of existing sweeps (the
imagination studies of each backend; docs/evaluation.md, Backend comparison from the studies): nothing is trained,
and the evaluations are cached where the report goes, so that they can be committed and aggregated later without
the checkpoints.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from imagine_phys.envs.registry import BackendName
from imagine_phys.experiments.aggregate import Summary, first_reached, summarize
from imagine_phys.experiments.sweep import SweepResult, run_sweep
from imagine_phys.experiments.sweep_spec import Condition, SweepSpec, finished_dir, load_spec

logger = logging.getLogger(__name__)
BACKENDS: tuple[str, ...] = tuple(name.value for name in BackendName)
TYPES = ("type1", "type2", "type3", "type4", "type5")


@dataclass(frozen=True)
class CompareSpec:
    """One agent config (a preset plus overrides) trained with several seeds on each backend."""

    preset: str = "quick"
    overrides: Mapping[str, Any] = field(default_factory=dict)
    seeds: tuple[int, ...] = (0, 1)
    backends: tuple[str, ...] = BACKENDS
    out: Path = Path("runs/compare_backends")
    eval_episodes_per_goal: int = 2
    behaviour_episodes_per_goal: int = 1
    eval_seed: int = 12345
    cpus_per_trial: float = 1.0
    speed_arenas: int = 64
    speed_steps: int = 200_000
    studies: tuple[tuple[Path, Path], ...] = ()
    """(sweep spec, its run directory) pairs whose finished ``condition`` trials are the trained runs; empty: this
    spec's own sweep (stage 1)."""
    condition: str = "cgh"
    """The studies' condition compared across backends."""
    cache: Path | None = None
    """Where evaluations are cached (None: ``out/eval``)."""

    def sweep(self) -> SweepSpec:
        conditions = tuple(Condition(b, {"backend": b}) for b in self.backends)
        return SweepSpec(name="compare_backends", conditions=conditions, seeds=self.seeds, preset=self.preset,
                         base=dict(self.overrides), out=self.out, cpus_per_trial=self.cpus_per_trial)

    def eval_settings(self) -> dict[str, Any]:
        return {"episodes_per_goal": self.eval_episodes_per_goal, "seed": self.eval_seed,
                "behaviour_episodes_per_goal": self.behaviour_episodes_per_goal}


@dataclass(frozen=True)
class TrainedRun:
    """A trained run to evaluate on every backend."""

    name: str
    train_backend: str
    seed: int
    run_dir: Path
    """Where its checkpoint is (it may be gone: then only a cached evaluation counts)."""
    metrics_dir: Path
    """Its config.json and metrics.jsonl (the run directory, or a sweep's stored copy)."""
    final_epoch: int | None = None
    """A finished study trial's last epoch: its cached evaluations are valid while they are of that epoch. None: of
    the checkpoint's modification time (a run that may still train)."""


def trained_runs(spec: CompareSpec, *, notify: Callable[[str], None] | None = None) -> list[TrainedRun]:
    """The runs stage 2 evaluates: every trial of the spec's own sweep, or the studies' finished trials of
    ``spec.condition`` (named ``<backend>-<trial>``; unfinished ones are skipped, said)."""
    if not spec.studies:
        return [TrainedRun(t.name, t.condition, t.seed, t.run_dir, t.run_dir) for t in spec.sweep().trials()]
    say = notify or logger.info
    runs = []
    for spec_path, runs_dir in spec.studies:
        study = load_spec(spec_path, out=runs_dir)
        trials = [t for t in study.trials() if t.condition == spec.condition]
        if not trials:
            names = sorted({c.name for c in study.conditions})
            raise ValueError(f"{spec_path} has no condition {spec.condition!r}: its conditions are {names}")
        for trial in trials:
            done = finished_dir(trial)
            backend = trial.config.loop.backend.value
            if done is None:
                say(f"{study.name}/{trial.name} is not finished: left out")
                continue
            runs.append(TrainedRun(f"{backend}-{trial.name}", backend, trial.seed, trial.run_dir, done,
                                   trial.config.loop.epochs))
    return runs


def train_all(spec: CompareSpec, **run_kwargs: Any) -> SweepResult:
    """Stage 1: every backend × seed (keyword arguments go to :func:`.sweep.run_sweep`)."""
    return run_sweep(spec.sweep(), **run_kwargs)


def evaluate_run(run_dir: Path, backend: str, settings: Mapping[str, Any]) -> dict[str, Any]:
    """SR (``imagine-phys eval`` keys) and behaviour of one trained run's greedy policy on ``backend``."""
    from grammar.split import make_split
    from imagine_phys.experiments.behaviour import behaviour
    from imagine_phys.training.evaluation import evaluate
    from imagine_phys.training.runner import load_trainer

    trainer = load_trainer(run_dir)
    try:
        result = evaluate(trainer.policy, backend, episodes_per_goal=int(settings["episodes_per_goal"]),
                          seed=int(settings["seed"]))
        split = make_split()
        goals = [g for g in (*split.train, *split.test) for _ in range(int(settings["behaviour_episodes_per_goal"]))]
        acts = behaviour(trainer.policy, goals, backend, seed=int(settings["seed"]) + 1)
    finally:
        trainer.close()
    return {"eval": result.to_json(), "behaviour": acts, "epoch": trainer.epoch, "episodes": trainer.episodes}


def transfer(spec: CompareSpec, *, notify: Callable[[str], None] | None = None,
             runs: Sequence[TrainedRun] | None = None) -> list[dict[str, Any]]:
    """Stage 2: one cell per (trained run, evaluation backend), cached in ``spec.cache`` (default ``out/eval``);
    ``runs`` defaults to :func:`trained_runs`."""
    say = notify or logger.info
    cells = []
    settings = spec.eval_settings()
    cache_dir = spec.cache if spec.cache is not None else spec.out / "eval"
    for run in runs if runs is not None else trained_runs(spec, notify=say):
        checkpoint = run.run_dir / "checkpoint.pt"
        checkpoint_time = checkpoint.stat().st_mtime if checkpoint.exists() else None
        for backend in spec.backends:
            cache = cache_dir / f"{run.name}-on-{backend}.json"
            cached = json.loads(cache.read_text()) if cache.exists() else None
            if cached and cached["settings"] == settings and (
                    cached["epoch"] == run.final_epoch if run.final_epoch is not None
                    else cached["checkpoint_mtime"] == checkpoint_time):
                cells.append(cached)
                continue
            if checkpoint_time is None:
                say(f"no checkpoint in {run.run_dir} and no evaluation of it on {backend} cached in {cache_dir}: "
                    "left out")
                continue
            say(f"evaluating {run.name} on {backend}")
            start = time.perf_counter()
            cell = {"run": run.name, "train_backend": run.train_backend, "eval_backend": backend, "seed": run.seed,
                    "settings": settings, "checkpoint_mtime": checkpoint_time,
                    **evaluate_run(run.run_dir, backend, settings), "seconds": time.perf_counter() - start}
            cache.parent.mkdir(parents=True, exist_ok=True)
            cache.write_text(json.dumps(cell, indent=1))
            cells.append(cell)
    return cells


def env_speed(backends: Sequence[str], *, arenas: int = 64, steps: int = 200_000, seed: int = 0,
              repeats: int = 3) -> dict[str, float]:
    """Stage 3: env-steps/s of each backend's vector env (``arenas`` arenas, uniform random actions, autoresets
    with goal-organised scenes included), best of ``repeats`` (the machine may be shared)."""
    from grammar.split import make_split
    from imagine_phys.training.evaluation import make_vector_env

    goals = list(make_split().train)
    rates = {}
    for backend in backends:
        best = 0.0
        for r in range(repeats):
            rng = np.random.default_rng(seed + r)
            env = make_vector_env(backend, arenas)
            env.reset(seed=seed + r, options={"goals": [goals[i] for i in rng.integers(0, len(goals), arenas)]})
            actions = rng.uniform(-1, 1, (100, arenas, 3)).astype(np.float32)
            batches = max(1, steps // arenas)
            start = time.perf_counter()
            for t in range(batches):
                env.step(actions[t % len(actions)])
            best = max(best, batches * arenas / (time.perf_counter() - start))
            env.close()
        rates[backend] = best
    return rates


# ---------------------------------------------------------------------------------------------- aggregation
@dataclass(frozen=True)
class TransferMatrix:
    """``summaries[metric][(train_backend, eval_backend)]`` over seeds; metrics are sr_train, sr_test, sr_type*."""

    backends: tuple[str, ...]
    summaries: dict[str, dict[tuple[str, str], Summary]]

    def arrays(self, metric: str) -> tuple[np.ndarray, np.ndarray]:
        """(mean, std) arrays indexed [train backend, eval backend]."""
        k = len(self.backends)
        mean, std = np.full((k, k), np.nan), np.full((k, k), np.nan)
        for i, a in enumerate(self.backends):
            for j, b in enumerate(self.backends):
                s = self.summaries[metric].get((a, b))
                if s is not None:
                    mean[i, j], std[i, j] = s.mean, s.std
        return mean, std


def sr_metrics(cell: Mapping[str, Any]) -> dict[str, float]:
    e = cell["eval"]
    values = {"sr_train": e["sr_train"], "sr_test": e["sr_test"]}
    values.update({f"sr_{t}": e["sr_by_type"][t] for t in TYPES})
    values.update({f"sr_{p.lower()}": v for p, v in e["sr_by_predicate"].items()})
    return values


def transfer_matrix(cells: Sequence[Mapping[str, Any]], backends: Sequence[str]) -> TransferMatrix:
    values: dict[str, dict[tuple[str, str], list[float]]] = {}
    for cell in cells:
        pair = (cell["train_backend"], cell["eval_backend"])
        for metric, v in sr_metrics(cell).items():
            values.setdefault(metric, {}).setdefault(pair, []).append(v)
    return TransferMatrix(tuple(backends), {m: {p: summarize(v) for p, v in d.items()} for m, d in values.items()})


def behaviour_table(
    cells: Sequence[Mapping[str, Any]], group: str = "all"
) -> dict[tuple[str, str], dict[str, Summary]]:
    """Per (train backend, eval backend): each behaviour statistic of ``group`` (all, Go, Grasp, Grow) over seeds."""
    values: dict[tuple[str, str], dict[str, list[float]]] = {}
    for cell in cells:
        stats = cell["behaviour"][group]
        entry = values.setdefault((cell["train_backend"], cell["eval_backend"]), {})
        for k, v in stats.items():
            if k != "episodes":
                entry.setdefault(k, []).append(float("nan") if v is None else v)
    return {pair: {k: summarize(v) for k, v in d.items()} for pair, d in values.items()}


@dataclass(frozen=True)
class Milestone:
    """A point of training a run reaches once: the first epoch whose logged ``key`` is at least ``threshold``."""

    key: str
    threshold: float
    label: str


def milestones() -> tuple[Milestone, ...]:
    """What the learning-speed table times: the learned reward, the social partner's descriptions, the policy."""
    from grammar.split import make_split

    n_train = len(make_split().train)
    return (Milestone("reward_f1", 0.9, "reward validation F1 ≥ 0.9"),
            Milestone("known_train", n_train, f"all {n_train} train goals described"),
            Milestone("sr_train", 0.5, "SR train ≥ 0.5"),
            Milestone("sr_grow", 0.25, "SR Grow (train goals) ≥ 0.25"))


def learning_speed(training: Mapping[str, Sequence[Sequence[Mapping[str, Any]]]]) -> dict[str, dict[str, list[float]]]:
    """Per training backend and milestone, the episodes each run took to reach it (NaN where it never did)."""
    return {backend: {m.key: [first_reached(rows, m.key, m.threshold) for rows in runs] for m in milestones()}
            for backend, runs in training.items()}


@dataclass(frozen=True)
class Comparison:
    """Everything the report shows."""

    spec: CompareSpec
    cells: list[dict[str, Any]]
    speed: dict[str, float]
    training: dict[str, list[list[dict[str, Any]]]]
    """Metric rows of every run, by training backend."""

    def to_json(self) -> dict[str, Any]:
        spec = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(self.spec).items()}
        spec["studies"] = [[str(a), str(b)] for a, b in self.spec.studies]
        return {"spec": spec, "speed_env_steps_per_s": self.speed, "cells": self.cells}


def collect(spec: CompareSpec, *, measure_speed: bool = True, notify: Callable[[str], None] | None = None
            ) -> Comparison:
    """Stages 2 and 3 on whatever runs stage 1 left (training must have run)."""
    from imagine_phys.experiments.runs import load_run

    runs = trained_runs(spec, notify=notify)
    cells = transfer(spec, notify=notify, runs=runs)
    speed = env_speed(spec.backends, arenas=spec.speed_arenas, steps=spec.speed_steps) if measure_speed else {}
    training: dict[str, list[list[dict[str, Any]]]] = {b: [] for b in spec.backends}
    for run in runs:
        if (run.metrics_dir / "config.json").exists():
            training[run.train_backend].append(load_run(run.metrics_dir).rows)
    return Comparison(spec, cells, speed, training)
