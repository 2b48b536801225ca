"""The Ray Tune engine of a sweep: each unfinished trial is one Tune trial reserving ``cpus_per_trial`` CPUs.

Locally ``start_local_ray`` starts a private Ray on this machine (all its CPUs by default), whose trial workers run
at the driver's priority (nice 0, not Ray's 15) unless ``RAY_worker_niceness`` is set; with ``address`` the sweep
joins an existing cluster (``ray start --head`` there; every node needs this package installed and the sweep's
``out`` on a shared filesystem, as trials write their run directories directly). Tune's own bookkeeping goes to
``out/_ray``; resumption is ours (run directories), not Tune's.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from imagine_phys.experiments.sweep_spec import (
    REPORTED,
    SweepSpec,
    Trial,
    TrialOutcome,
    TrialState,
    outcome_of,
    run_trial,
)
from imagine_phys.training.config import TrainConfig

#: Ray's setting for the nice value its worker processes give themselves (Ray's default: 15).
WORKER_NICENESS_ENV = "RAY_worker_niceness"


def start_local_ray(num_cpus: int | None) -> None:
    """Start a private local Ray whose workers keep the driver's priority (nice 0) unless ``RAY_worker_niceness`` is
    set. Ray nices its workers to 15, so that anything else run on the machine, even a shell loop, takes the CPU from
    the trials; here the trials are the work, and the driver only waits on them."""
    import ray

    os.environ.setdefault(WORKER_NICENESS_ENV, "0")  # read by the raylet this call spawns, which the workers inherit
    ray.init(num_cpus=num_cpus, include_dashboard=False)


def _trainable_for(payload: Mapping[str, dict[str, Any]], threads: int) -> Any:
    """The Tune function trainable: rebuilds its trial from ``payload`` and trains it, reporting every epoch."""

    def trainable(params: dict[str, Any]) -> None:
        from ray import tune

        entry = payload[params["trial"]]
        trial = Trial(params["trial"], entry["condition"], entry["seed"], TrainConfig.from_dict(entry["config"]),
                      Path(entry["run_dir"]))

        reported = []

        def report(row: dict[str, Any]) -> None:
            reported.append(row["epoch"])
            tune.report({k: row[k] for k in REPORTED if k in row and isinstance(row[k], (int, float))})

        outcome = run_trial(trial, threads=threads, on_epoch=report)
        if not reported:  # resumed at its last epoch: nothing left to train, report where it stands
            tune.report({k: v for k, v in outcome.last.items() if isinstance(v, (int, float))})

    return trainable


def run_on_ray(
    spec: SweepSpec,
    trials: Sequence[Trial],
    states: Mapping[str, TrialState],
    *,
    address: str | None = None,
    num_cpus: int | None = None,
    verbose: int = 1,
) -> list[TrialOutcome]:
    """Run ``trials`` as one Tune grid; returns their outcomes (``failed`` with Tune's error where one raised)."""
    if not trials:
        return []
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray
    from ray import tune

    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address)
        else:
            start_local_ray(num_cpus or os.cpu_count())
    payload = {t.name: {"condition": t.condition, "seed": t.seed, "config": t.config.to_dict(),
                        "run_dir": str(t.run_dir.resolve())} for t in trials}
    on_gpu = any(t.config.loop.device.startswith("cuda") for t in trials)
    resources = {"cpu": spec.cpus_per_trial, "gpu": spec.gpus_per_trial or (1.0 if on_gpu else 0.0)}
    tuner = tune.Tuner(
        tune.with_resources(_trainable_for(payload, spec.threads), resources),
        param_space={"trial": tune.grid_search([t.name for t in trials])},
        tune_config=tune.TuneConfig(trial_name_creator=_trial_name, trial_dirname_creator=_trial_name),
        run_config=tune.RunConfig(name=spec.name, storage_path=str((spec.out / "_ray").resolve()), verbose=verbose),
    )
    try:
        grid = tuner.fit()
    finally:
        if started:
            ray.shutdown()
    errors = {}
    for index in range(len(grid)):  # ResultGrid is indexable (its stubs declare no __iter__)
        result = grid[index]
        if result.error is not None and result.config is not None:
            errors[result.config["trial"]] = f"{type(result.error).__name__}: {result.error}"
    return [outcome_of(t, "failed", errors[t.name]) if t.name in errors
            else outcome_of(t, "resumed" if states[t.name] is TrialState.PARTIAL else "trained") for t in trials]


def _trial_name(trial: Any) -> str:
    return str(trial.config["trial"])
