"""A sweep's grid and its trials: the spec (conditions × seeds), each trial's run-directory state, training one trial.

The engines that run the trials (``experiments.sweep``: sequential or Ray Tune via ``experiments.sweep_ray``)
build on this module, so neither imports the other.

A sweep spec is a TOML file::

    name = "quick_imagination"
    preset = "quick"                 # a key of imagine_phys.training.config.PRESETS
    out = "runs/sweeps/quick_imagination"   # relative paths are relative to the working directory
    results = "docs/results/my_study"   # optional: committed results whose trials/<trial>/ count as finished
    seeds = [0, 1]
    cpus_per_trial = 1               # each trial's CPU share = its torch threads

    [base]                           # overrides of the preset for every trial
    epochs = 3                       # LoopConfig fields, plus architecture = "ma" | "fa"
    reward_train = { max_epochs = 20 }   # a table per other section (ddpg, her, replay, reward_model, reward_train)

    [[conditions]]
    name = "none"
    imagination = "none"

    [[conditions]]
    name = "cgh"
    imagination = "cgh"
    imagination_from_epoch = 1

Trial ``<condition>-s<seed>`` trains into ``out/<condition>-s<seed>``. Running a sweep again skips finished trials
(their ``sweep_trial.json`` says so), resumes interrupted ones from their checkpoint, and starts the rest; a run
directory whose stored config differs from the trial's (other than ``epochs`` and ``device``) is an error rather than
a silent mix. Raising ``epochs`` in the spec continues finished trials.

Run directories live outside the git checkout and are lost with the machine; a study's report is committed. So a spec
may name ``results`` (``--results`` overrides it), a directory whose ``trials/<trial>/`` holds a copy of each finished
trial's small files (config.json, metrics.jsonl, sweep_trial.json: what ``scripts/imagination_study_report.py``
copies there). A trial whose run directory is missing or not finished but whose stored copy is finished (marked so,
with every epoch logged) is DONE and not run again; the run directory wins when it is finished itself. A stored copy
of another config is an error, as for a run directory.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

from imagine_phys.experiments.runs import TRIAL_FILE
from imagine_phys.training.config import PRESETS, TrainConfig
from imagine_phys.training.run_dir import CHECKPOINT_FILE, CONFIG_FILE, METRICS_CSV, METRICS_JSONL, atomic_write_bytes

logger = logging.getLogger(__name__)
SECTIONS = ("ddpg", "her", "replay", "reward_model", "reward_train")
#: Keys of the metric rows reported to Ray Tune and kept in trial outcomes.
REPORTED = ("epoch", "episodes", "sr_train", "sr_test", "reward_f1", "ic_train", "ic_test", "known_train",
            "imagined", "imagined_test")
#: Config keys a resumed run may change (``train`` takes them from the new config).
MUTABLE_KEYS = ("epochs", "device")
#: Settings that change how fast a trial runs but never its results (the judgement cache gives the same batches,
#: docs/agent.md, Judgement cache): a resumed trial may differ in them.
SPEED_ONLY_KEYS = (("her", "cache_judgements"),)
#: The folder of a results directory holding the stored copies of finished trials, one ``<trial>/`` each.
STORED_DIR = "trials"
#: The files of a trial kept in its stored copy (never its checkpoint: too big to commit).
STORED_FILES = (CONFIG_FILE, METRICS_JSONL, TRIAL_FILE)

EpochHook = Callable[[dict[str, Any]], None]


class SweepError(ValueError):
    """A sweep spec or run directory that cannot be used as asked."""


def apply_overrides(config: TrainConfig, overrides: Mapping[str, Any]) -> TrainConfig:
    """``config`` with loop fields (and ``architecture``) set from top-level keys and other sections from tables."""
    data = config.to_dict()
    for key, value in overrides.items():
        if key in SECTIONS:
            if not isinstance(value, Mapping):
                raise SweepError(f"override {key!r} must be a table of {key} fields, got {value!r}")
            data[key] = {**data[key], **value}
        elif key == "architecture":
            data["ddpg"]["architecture"] = value
        elif key in data["loop"]:
            data["loop"][key] = value
        else:
            raise SweepError(f"unknown override {key!r}: use a LoopConfig field, architecture, or a table of "
                             f"{', '.join(SECTIONS)}")
    try:
        return TrainConfig.from_dict(data)
    except (TypeError, ValueError) as err:
        raise SweepError(f"bad overrides {dict(overrides)}: {err}") from err


@dataclass(frozen=True)
class Condition:
    """One column of the grid: a name and the overrides it applies on top of the sweep's base."""

    name: str
    overrides: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Trial:
    """One (condition, seed) cell: its full config and run directory."""

    name: str
    condition: str
    seed: int
    config: TrainConfig
    run_dir: Path
    stored: Path | None = None
    """Its copy under the sweep's results directory (``results/trials/<name>``); None when the sweep names none."""


@dataclass(frozen=True)
class SweepSpec:
    """Conditions × seeds on a base preset; see the module docstring for the TOML form."""

    name: str
    conditions: tuple[Condition, ...]
    seeds: tuple[int, ...] = (0,)
    preset: str = "quick"
    base: Mapping[str, Any] = field(default_factory=dict)
    out: Path = Path("runs/sweeps/sweep")
    results: Path | None = None
    """A directory whose ``trials/<trial>/`` copies of finished trials count as finished (see the module docstring)."""
    cpus_per_trial: float = 1.0
    """CPUs reserved per trial; its torch threads are ``max(1, floor(cpus_per_trial))``."""
    gpus_per_trial: float = 0.0
    """GPUs reserved per trial on Ray; 0 means one GPU for trials with ``device = "cuda"`` and none otherwise (set
    e.g. 0.25 to share a GPU between four trials)."""

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise SweepError(f"unknown preset {self.preset!r}: presets are {', '.join(PRESETS)}")
        if not self.conditions:
            raise SweepError("a sweep needs at least one condition")
        names = [c.name for c in self.conditions]
        if len(set(names)) != len(names):
            raise SweepError(f"condition names must be unique, got {names}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise SweepError(f"seeds must be a non-empty list of distinct ints, got {list(self.seeds)}")
        if self.cpus_per_trial <= 0:
            raise SweepError("cpus_per_trial must be positive")

    @property
    def threads(self) -> int:
        """torch threads per trial: its CPU share (1 when trials share a machine one core each)."""
        return max(1, math.floor(self.cpus_per_trial))

    def base_config(self) -> TrainConfig:
        return apply_overrides(PRESETS[self.preset], self.base)

    def trials(self) -> list[Trial]:
        """The grid, seed-major (every condition of seed 0, then of seed 1, ...: a sweep cut short still holds
        complete comparisons); every config is built (and validated) here."""
        base = self.base_config()
        configs = [(condition, apply_overrides(base, condition.overrides)) for condition in self.conditions]
        trials = []
        for seed in self.seeds:
            for condition, config in configs:
                name = f"{condition.name}-s{seed}"
                stored = self.results / STORED_DIR / name if self.results is not None else None
                trials.append(Trial(name, condition.name, seed, config.with_overrides(seed=seed), self.out / name,
                                    stored))
        return trials


def load_spec(path: str | Path, *, out: str | Path | None = None, results: str | Path | None = None) -> SweepSpec:
    """Read a TOML sweep spec (``out`` overrides its output directory, ``results`` its results directory)."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # Python 3.10: the backport (a dependency there)
        import tomli as tomllib
    path = Path(path)
    data = tomllib.loads(path.read_text())
    return spec_from_dict(data, default_name=path.stem, out=out, results=results)


def spec_from_dict(data: Mapping[str, Any], *, default_name: str = "sweep", out: str | Path | None = None,
                   results: str | Path | None = None) -> SweepSpec:
    """A spec from the TOML form's data; ``out`` and ``results`` override the data's."""
    known = {"name", "preset", "out", "results", "seeds", "cpus_per_trial", "gpus_per_trial", "base", "conditions"}
    unknown = set(data) - known
    if unknown:
        raise SweepError(f"unknown sweep keys {sorted(unknown)}: keys are {', '.join(sorted(known))}")
    conditions = []
    for entry in data.get("conditions", []):
        entry = dict(entry)
        if "name" not in entry:
            raise SweepError(f"every [[conditions]] entry needs a name, got {entry}")
        conditions.append(Condition(str(entry.pop("name")), entry))
    name = str(data.get("name", default_name))
    results = results if results is not None else data.get("results")
    return SweepSpec(
        name=name,
        conditions=tuple(conditions),
        seeds=tuple(int(s) for s in data.get("seeds", (0,))),
        preset=str(data.get("preset", "quick")),
        base=dict(data.get("base", {})),
        out=Path(out if out is not None else data.get("out", f"runs/sweeps/{name}")),
        results=Path(results) if results is not None else None,
        cpus_per_trial=float(data.get("cpus_per_trial", 1.0)),
        gpus_per_trial=float(data.get("gpus_per_trial", 0.0)),
    )


# ---------------------------------------------------------------------------------------------- trial state
class TrialState(str, Enum):
    NEW = "new"
    PARTIAL = "partial"
    """Started and not finished: resumes from its checkpoint (or restarts if it died before the first one)."""
    DONE = "done"


def _comparable(config: Mapping[str, Any]) -> dict[str, Any]:
    """A config as plain JSON without the mutable keys; stored configs are normalised through ``TrainConfig`` so a
    field added since (with its default) does not count as a difference."""
    with contextlib.suppress(TypeError, ValueError):  # a config of another version is compared as stored
        config = TrainConfig.from_dict(dict(config)).to_dict()
    plain = json.loads(json.dumps(config))
    for key in MUTABLE_KEYS:
        plain["loop"].pop(key, None)
    for section, key in SPEED_ONLY_KEYS:
        plain.get(section, {}).pop(key, None)
    return plain


def _config_diff(directory: Path, trial: Trial) -> str | None:
    """How the config stored in ``directory`` differs from the trial's (beyond ``epochs``/``device``); None when it
    does not, or when there is none."""
    stored_path = directory / CONFIG_FILE
    if not stored_path.exists():
        return None
    stored, wanted = _comparable(json.loads(stored_path.read_text())), _comparable(trial.config.to_dict())
    if stored == wanted:
        return None
    diff = sorted(f"{s}.{k}" for s in wanted for k in wanted[s] if stored.get(s, {}).get(k) != wanted[s][k])
    return ", ".join(diff) or "sections"


def check_run_dir(trial: Trial) -> None:
    """Refuse a run directory holding a run of another config (beyond ``epochs``/``device``)."""
    diff = _config_diff(trial.run_dir, trial)
    if diff is not None:
        raise SweepError(f"{trial.run_dir} holds a run of another config (differs in {diff})"
                         ": remove it or change the sweep's out")


def check_stored(trial: Trial) -> None:
    """Refuse a stored copy (``trial.stored``) of another config than the trial's: counting it as finished would mix
    two configs in one condition."""
    diff = _config_diff(trial.stored, trial) if trial.stored is not None else None
    if diff is not None:
        raise SweepError(f"{trial.stored} (the stored results of trial {trial.name}, run directory {trial.run_dir}) "
                         f"holds a run of another config (differs in {diff}): remove it or change the sweep's results")


def check_trial(trial: Trial) -> None:
    """Both checks: the trial's run directory and its stored copy hold runs of its config, if anything."""
    check_run_dir(trial)
    check_stored(trial)


def read_marker(run_dir: Path) -> dict[str, Any]:
    path = run_dir / TRIAL_FILE
    return json.loads(path.read_text()) if path.exists() else {}


def _write_marker(trial: Trial, *, finished: bool, epochs: int) -> None:
    marker = {"name": trial.name, "condition": trial.condition, "seed": trial.seed, "finished": finished,
              "epochs": epochs}
    atomic_write_bytes(trial.run_dir / TRIAL_FILE, json.dumps(marker, indent=2).encode())


def _epochs_logged(run_dir: Path) -> int:
    path = run_dir / METRICS_JSONL
    return sum(1 for line in path.read_text().splitlines() if line.strip()) if path.exists() else 0


def _finished_in(directory: Path, epochs: int) -> bool:
    """``directory`` holds a config and a run marked finished with at least ``epochs`` epochs, all logged."""
    if not (directory / CONFIG_FILE).exists():
        return False
    marker = read_marker(directory)
    return bool(marker.get("finished")) and marker.get("epochs", 0) >= epochs and _epochs_logged(directory) >= epochs


def finished_dir(trial: Trial) -> Path | None:
    """Where the trial's finished results are: its run directory when finished there, else its stored copy when
    finished there (refused by ``check_stored`` if of another config), else None."""
    epochs = trial.config.loop.epochs
    if _finished_in(trial.run_dir, epochs):
        return trial.run_dir
    if trial.stored is not None and _finished_in(trial.stored, epochs):
        check_stored(trial)
        return trial.stored
    return None


def trial_state(trial: Trial) -> TrialState:
    """DONE when the sweep marked it finished with at least the asked epochs, in its run directory or its stored copy
    (``finished_dir``); PARTIAL when anything was written to the run directory."""
    if finished_dir(trial) is not None:
        return TrialState.DONE
    return TrialState.PARTIAL if (trial.run_dir / CONFIG_FILE).exists() else TrialState.NEW


def is_stored(trial: Trial) -> bool:
    """The trial counts as finished from its stored copy only (its run directory missing or not finished)."""
    directory = finished_dir(trial)
    return directory is not None and directory != trial.run_dir


# ---------------------------------------------------------------------------------------------- running
@dataclass(frozen=True)
class TrialOutcome:
    """What happened to one trial in this invocation, and its last metrics."""

    name: str
    condition: str
    seed: int
    run_dir: str
    status: str
    """``skipped`` (already finished), ``trained``, ``resumed`` or ``failed``."""
    epochs_done: int
    last: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    stored: bool = False
    """Skipped as finished in its stored copy, which ``run_dir`` then names: nothing of it is in the sweep's out."""


def _last_metrics(run_dir: Path) -> dict[str, Any]:
    path = run_dir / METRICS_JSONL
    if not path.exists():
        return {}
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    row = json.loads(lines[-1]) if lines else {}
    return {k: row[k] for k in REPORTED if k in row}


def outcome_of(trial: Trial, status: str, error: str | None = None) -> TrialOutcome:
    return TrialOutcome(trial.name, trial.condition, trial.seed, str(trial.run_dir), status,
                        _epochs_logged(trial.run_dir), _last_metrics(trial.run_dir), error)


def skipped_outcome(trial: Trial) -> TrialOutcome:
    """The outcome of a finished trial left alone, read from where its results are (run directory or stored copy)."""
    directory = finished_dir(trial) or trial.run_dir
    return TrialOutcome(trial.name, trial.condition, trial.seed, str(directory), "skipped", _epochs_logged(directory),
                        _last_metrics(directory), stored=directory != trial.run_dir)


def run_trial(trial: Trial, *, threads: int = 1, on_epoch: EpochHook | None = None) -> TrialOutcome:
    """Train (or resume, or skip) one trial in this process with ``threads`` torch threads."""
    import torch

    from imagine_phys.training.runner import train

    state = trial_state(trial)
    if state is TrialState.DONE:
        return skipped_outcome(trial)
    check_run_dir(trial)
    torch.set_num_threads(threads)
    resume = state is TrialState.PARTIAL
    if resume and not (trial.run_dir / CHECKPOINT_FILE).exists():
        for name in (METRICS_JSONL, METRICS_CSV):  # rows of an epoch that never reached a checkpoint
            (trial.run_dir / name).unlink(missing_ok=True)
    epochs = trial.config.loop.epochs
    _write_marker(trial, finished=False, epochs=epochs)
    hook = (lambda _trainer, row: on_epoch(row)) if on_epoch is not None else None
    rows = train(trial.config, trial.run_dir, resume=resume, show_progress=False, on_epoch=hook)
    if len(rows) >= epochs:
        _write_marker(trial, finished=True, epochs=epochs)
    return outcome_of(trial, "resumed" if resume else "trained")
