"""Sweeps: a grid of conditions × seeds (``experiments.sweep_spec``, with the TOML form), one run directory per
trial, resumable, on Ray Tune (``experiments.sweep_ray``) or sequentially here."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from imagine_phys.experiments.sweep_spec import (
    SweepError,
    SweepSpec,
    Trial,
    TrialOutcome,
    TrialState,
    check_trial,
    is_stored,
    outcome_of,
    run_trial,
    skipped_outcome,
    trial_state,
)
from imagine_phys.training.run_dir import atomic_write_bytes

logger = logging.getLogger(__name__)


def run_sequential(trials: Sequence[Trial], *, threads: int = 1) -> list[TrialOutcome]:
    """Every trial in turn in this process; a failing trial is recorded and the others still run."""
    outcomes = []
    for trial in trials:
        logger.info("trial %s (%s)", trial.name, trial_state(trial).value)
        try:
            outcomes.append(run_trial(trial, threads=threads))
        except Exception as err:  # one failed trial must not lose the others
            logger.exception("trial %s failed", trial.name)
            outcomes.append(outcome_of(trial, "failed", f"{type(err).__name__}: {err}"))
    return outcomes


def ray_available() -> bool:
    try:
        import ray  # noqa: F401
        from ray import tune  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class SweepResult:
    """The outcomes of one invocation and how it ran (``ray`` or ``sequential``)."""

    spec: SweepSpec
    outcomes: tuple[TrialOutcome, ...]
    engine: str

    @property
    def failed(self) -> list[TrialOutcome]:
        return [o for o in self.outcomes if o.status == "failed"]


def run_sweep(
    spec: SweepSpec,
    *,
    sequential: bool = False,
    address: str | None = None,
    num_cpus: int | None = None,
    notify: Callable[[str], None] | None = None,
) -> SweepResult:
    """Run every unfinished trial: as Ray Tune trials when ray is importable (locally, or on the cluster at
    ``address``) unless ``sequential``; otherwise one after another here. Trials finished in the spec's ``results``
    (their stored copy) are not run. ``notify`` gets user-facing messages."""
    say = notify or logger.info
    trials = spec.trials()
    for trial in trials:
        check_trial(trial)  # fail before launching anything
    states = {t.name: trial_state(t) for t in trials}
    done = sum(s is TrialState.DONE for s in states.values())
    stored = sum(is_stored(t) for t in trials)
    say(f"sweep {spec.name}: {len(trials)} trials ({done} finished"
        + (f", {stored} of them in the stored results in {spec.results}" if stored else "")
        + f", {sum(s is TrialState.PARTIAL for s in states.values())} to resume) in {spec.out}")
    engine = "sequential"
    if not sequential and not ray_available():
        say("ray is not installed (pip install 'imagine-phys[sweep]'): running the trials sequentially here")
        if address:
            raise SweepError("--address needs ray: pip install 'imagine-phys[sweep]'")
    elif not sequential:
        engine = "ray"
    spec.out.mkdir(parents=True, exist_ok=True)
    _write_spec(spec, engine if done < len(trials) else None)
    if engine == "ray":
        from imagine_phys.experiments.sweep_ray import run_on_ray

        todo = [t for t in trials if states[t.name] is not TrialState.DONE]
        ran = {o.name: o for o in run_on_ray(spec, todo, {t.name: states[t.name] for t in todo},
                                              address=address, num_cpus=num_cpus)}
        outcomes = [ran.get(t.name) or skipped_outcome(t) for t in trials]
    else:
        outcomes = run_sequential(trials, threads=spec.threads)
    return SweepResult(spec, tuple(outcomes), engine)


def _write_spec(spec: SweepSpec, engine: str | None) -> None:
    """``out/sweep.json``: the spec as run, and the engine of the last invocation that trained something."""
    path = spec.out / "sweep.json"
    if engine is None:
        engine = json.loads(path.read_text()).get("last_engine") if path.exists() else None
    data = {"name": spec.name, "preset": spec.preset, "base": dict(spec.base), "seeds": list(spec.seeds),
            "conditions": [{"name": c.name, **c.overrides} for c in spec.conditions],
            "results": str(spec.results) if spec.results is not None else None,
            "cpus_per_trial": spec.cpus_per_trial, "gpus_per_trial": spec.gpus_per_trial, "last_engine": engine}
    atomic_write_bytes(path, json.dumps(data, indent=2).encode())
