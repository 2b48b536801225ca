"""The reward-architecture comparison of the paper (paper, Supplementary Table 3): MAR vs FAR trained on final states,
tested on states from any time step of other episodes (docs/evaluation.md, Reward F1).

Protocol, per seed (the same episode split and test states for both architectures):

- *training episodes*: episodes whose organised and pursued goals are both in G_train, minus a held-out fraction;
  their final states s_T with the social partner's **train** descriptions form the reward memory (positives = said
  train goals, negatives = the other known train goals); a small slice of them is the early-stopping validation set;
- *test states*: states s_t, t uniform in 1..T, of the held-out episodes (every other episode: the held-out
  fraction and all episodes that involve a test goal), labelled for every goal of G_train ∪ G_test by the
  observation oracle (the social partner's rules);
- F1 per goal, macro-averaged over G_train, over G_test and over each generalization type; mean ± std over seeds.

Training follows the reward trainer (balanced batches of 512 goal slots, BCE, Adam 1e-3, early stopping on the
validation macro-F1 with the best weights restored) with a wall-clock cap per run.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from grammar.split import TYPE_NAMES, make_split
from imagine_phys.envs.obs_oracle import ObservationOracle
from imagine_phys.reward.dataset import TrajectoryDataset
from imagine_phys.reward.encoder import EncoderKind
from imagine_phys.reward.memory import RewardMemory
from imagine_phys.reward.metrics import per_goal_f1
from imagine_phys.reward.models import RewardArchitecture, RewardModel, RewardModelConfig
from imagine_phys.reward.or_net import OrNetRecipe
from imagine_phys.reward.trainer import RewardTrainConfig, RewardTrainer

#: The paper's Table 3 (mean ± std over 10 seeds).
PAPER = {"mar": {"f1_train": (0.98, 0.02), "f1_test": (0.64, 0.22)},
         "far": {"f1_train": (0.60, 0.10), "f1_test": (0.22, 0.05)}}


@dataclass(frozen=True)
class TableConfig:
    """Budget and protocol of the comparison."""

    architectures: tuple[str, ...] = tuple(a.value for a in RewardArchitecture)
    """Reward architectures to compare."""
    seeds: tuple[int, ...] = (0, 1)
    """Seeds (episode split, test states, initialisation, batches)."""
    max_epochs: int = 100
    """Epochs per run (upper bound)."""
    batches_per_epoch: int = 200
    """Batches per epoch."""
    patience: int = 15
    """Early stopping: epochs without a better validation macro-F1."""
    minutes_per_run: float | None = None
    """Wall-clock cap on training per run (the best weights so far are kept); None = no cap."""
    heldout_fraction: float = 0.2
    """Fraction of train-goal episodes held out for testing."""
    val_fraction: float = 0.05
    """Fraction of the training final states used for early stopping."""
    test_states: int = 50_000
    """Test states drawn from the held-out episodes."""
    far_shuffle_slots: bool = False
    """Shuffle object slots of FAR's training states (the scene puts the goal object in slot 0)."""
    eval_chunk: int = 4096
    """States per batched evaluation call."""
    encoder: EncoderKind = RewardModelConfig.encoder
    """Goal encoder of both architectures (``RewardModelConfig.encoder``): the original's LSTM or sums of word
    vectors (``"bag"``)."""
    or_net: OrNetRecipe = RewardModelConfig.or_net
    """MAR's OR net (``RewardModelConfig.or_net``); used only when no ``or_module`` is passed to :func:`run_table`."""
    restarts: int = 0
    """Extra fits from fresh weights while the best validation F1 is under ``restart_below`` (the best is kept;
    ``RewardTrainConfig.restarts``)."""
    restart_below: float = 0.99
    """The validation F1 under which a run is refitted, while it has restarts left."""
    restart_architectures: tuple[str, ...] = ("mar", "far")
    """Architectures that get ``restarts``; the others are fitted once (FAR's validation F1 stays far under 0.99,
    so its refits only cost time)."""

    def __post_init__(self) -> None:
        known = [a.value for a in RewardArchitecture]
        unknown = [a for a in self.restart_architectures if a not in known]
        if unknown:  # a misspelt name would otherwise silently fit that architecture once
            raise ValueError(f"restart_architectures: unknown {unknown}; choose among {known}")


@dataclass(frozen=True)
class EpisodeSplit:
    """Episode ids used for training and for testing."""

    train: np.ndarray
    heldout: np.ndarray


@dataclass(frozen=True)
class FitSummary:
    """What a capped training run did."""

    epochs: int
    best_epoch: int
    best_val_f1: float
    batches: int
    seconds: float
    stopped_by: str
    """``"patience"``, ``"max_epochs"`` or ``"time"``."""
    fit_scores: tuple[float, ...] = ()
    """Best validation F1 of each fit: the first, then each restart (``TableConfig.restarts``)."""
    kept_fit: int = 0
    """Index in ``fit_scores`` of the fit whose weights were kept."""


@dataclass(frozen=True)
class RunResult:
    """Scores of one (architecture, seed) run."""

    architecture: str
    seed: int
    f1_train: float
    f1_test: float
    by_type: dict[str, float]
    fit: FitSummary
    eval_seconds: float
    per_goal: dict[str, float] = field(default_factory=dict)


def train_goal_episodes(dataset: TrajectoryDataset) -> np.ndarray:
    """(N,) bool: the episode's organised goal and pursued goal (if any) are in G_train."""
    n_train = len(make_split().train)
    return (dataset.goal < n_train) & (dataset.pursued < n_train)


def split_episodes(dataset: TrajectoryDataset, heldout_fraction: float, rng: np.random.Generator) -> EpisodeSplit:
    """Train = train-goal episodes minus a random ``heldout_fraction``; held out = all the others."""
    candidates = np.flatnonzero(train_goal_episodes(dataset))
    n_out = round(heldout_fraction * len(candidates))
    out = rng.choice(candidates, size=n_out, replace=False)
    train = np.setdiff1d(candidates, out)
    heldout = np.setdiff1d(np.arange(len(dataset)), train)
    return EpisodeSplit(train, heldout)


def training_memory(dataset: TrajectoryDataset, episodes: np.ndarray) -> RewardMemory:
    """A reward memory of the episodes' final states with the train descriptions said about them."""
    memory = RewardMemory(capacity=max(1, len(episodes)))
    memory.add(dataset.final_states(episodes), [dataset.said(int(e), "train") for e in episodes])
    return memory


def test_sample(
    dataset: TrajectoryDataset, episodes: np.ndarray, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(states (M, 240), labels (M, G) over ``dataset.goals``) at uniform (episode, t ∈ 1..T) of ``episodes``."""
    eps = rng.choice(episodes, size=count)
    steps = rng.integers(1, dataset.episode_steps + 1, size=count)
    states = dataset.states(eps, steps)
    return states, ObservationOracle().all_pairs(states, list(dataset.goals))


def fit_capped(
    model: RewardModel, memory: RewardMemory, goals: Sequence[str], config: RewardTrainConfig,
    deadline: float | None = None,
) -> FitSummary:
    """The reward trainer's update (validation slice, balanced batches, early stopping, best weights restored),
    also stopped after the epoch that passes ``deadline`` (a ``time.perf_counter()`` value)."""
    start = time.perf_counter()
    trainer = RewardTrainer(model, config)
    result = trainer.fit(memory, goals, deadline=deadline)
    return FitSummary(result.epochs, result.best_epoch, result.best_score, trainer.steps,
                      time.perf_counter() - start, result.stopped_by, result.fit_scores, result.kept_fit)


def predict(model: RewardModel, states: np.ndarray, goals: Sequence[str], chunk: int = 4096) -> np.ndarray:
    """(M, G) bool: the model's judgement of every (state, goal) pair, in batched chunks."""
    out = np.empty((len(states), len(goals)), dtype=bool)
    for start in range(0, len(states), chunk):
        out[start:start + chunk] = model.judge_pairs(states[start:start + chunk], list(goals)).cpu().numpy()
    return out


def f1_scores(pred: np.ndarray, labels: np.ndarray, goals: Sequence[str]) -> tuple[float, float, dict[str, float],
                                                                                    dict[str, float]]:
    """(macro-F1 on G_train, on G_test, per generalization type, per goal) over the columns ``goals``."""
    split = make_split()
    per_goal = per_goal_f1(pred, labels)
    index = {g: i for i, g in enumerate(goals)}

    def macro(subset: Sequence[str]) -> float:
        values = per_goal[[index[g] for g in subset if g in index]]
        values = values[~np.isnan(values)]
        return float(values.mean()) if values.size else float("nan")

    by_type = {t: macro(split.test_by_type[t]) for t in TYPE_NAMES}
    return macro(split.train), macro(split.test), by_type, dict(zip(goals, per_goal.tolist(), strict=True))


def run_one(
    dataset: TrajectoryDataset, architecture: str, seed: int, config: TableConfig, episodes: EpisodeSplit,
    test: tuple[np.ndarray, np.ndarray], or_module: nn.Module | None = None,
) -> RunResult:
    """Train one architecture on the training episodes' final states and score it on the test states."""
    split = make_split()
    memory = training_memory(dataset, episodes.train)
    known = [g for g, n in zip(split.train, memory.labels(split.train).sum(axis=0), strict=True) if n > 0]
    arch = RewardArchitecture(architecture)
    model = RewardModel(RewardModelConfig(architecture=arch, seed=seed, encoder=config.encoder, or_net=config.or_net),
                        or_module=or_module if arch is RewardArchitecture.MAR else None)
    train_config = RewardTrainConfig(
        max_epochs=config.max_epochs, batches_per_epoch=config.batches_per_epoch, patience=config.patience,
        val_recent=len(memory), val_fraction=config.val_fraction, seed=seed,
        shuffle_slots=config.far_shuffle_slots and arch is RewardArchitecture.FAR,
        restarts=config.restarts if architecture in config.restart_architectures else 0,
        restart_below=config.restart_below,
    )
    deadline = None if config.minutes_per_run is None else time.perf_counter() + 60.0 * config.minutes_per_run
    fit = fit_capped(model, memory, known, train_config, deadline)
    start = time.perf_counter()
    states, labels = test
    pred = predict(model, states, dataset.goals, config.eval_chunk)
    f1_train, f1_test, by_type, per_goal = f1_scores(pred, labels, dataset.goals)
    return RunResult(architecture, seed, f1_train, f1_test, by_type, fit, time.perf_counter() - start, per_goal)


def aggregate(values: Sequence[float]) -> dict[str, float | None]:
    """Mean and population std (ddof = 0, as numpy) of the defined values; None where none is defined."""
    defined = np.asarray([v for v in values if v is not None and not math.isnan(v)], dtype=np.float64)
    if not defined.size:
        return {"mean": None, "std": None}
    return {"mean": float(defined.mean()), "std": float(defined.std())}


def summarise(runs: Sequence[RunResult], budget: dict[str, Any]) -> dict[str, Any]:
    """The table: per architecture mean ± std over seeds of F1 train, F1 test and F1 per type, plus the budget."""
    table: dict[str, Any] = {}
    for arch in dict.fromkeys(r.architecture for r in runs):
        mine = [r for r in runs if r.architecture == arch]
        table[arch] = {
            "f1_train": aggregate([r.f1_train for r in mine]),
            "f1_test": aggregate([r.f1_test for r in mine]),
            "by_type": {t: aggregate([r.by_type[t] for r in mine]) for t in TYPE_NAMES},
        }
    table["budget"] = budget
    return table


def run_record(run: RunResult) -> dict[str, Any]:
    """One run's scores and training summary, for the budget's ``runs`` list."""
    return {"architecture": run.architecture, "seed": run.seed, "f1_train": run.f1_train, "f1_test": run.f1_test,
            "by_type": run.by_type, **asdict(run.fit), "eval_seconds": run.eval_seconds}


def run_table(
    dataset: TrajectoryDataset, config: TableConfig = TableConfig(), *, or_module: nn.Module | None = None,
    on_run: Callable[[RunResult], None] | None = None, extra_budget: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Every (seed, architecture) run of the protocol; returns the JSON table (see :func:`summarise`)."""
    load_before = os.getloadavg()
    start = time.perf_counter()
    runs: list[RunResult] = []
    split_sizes: dict[str, int] = {}
    for seed in config.seeds:
        rng = np.random.default_rng(seed)
        episodes = split_episodes(dataset, config.heldout_fraction, rng)
        test = test_sample(dataset, episodes.heldout, config.test_states, rng)
        split_sizes = {"train_episodes": len(episodes.train), "heldout_episodes": len(episodes.heldout)}
        for arch in config.architectures:
            run = run_one(dataset, arch, seed, config, episodes, test, or_module)
            runs.append(run)
            if on_run is not None:
                on_run(run)
    budget = {
        "dataset": {"trajectories": len(dataset), **split_sizes, "test_states": config.test_states,
                    **{k: dataset.manifest.get(k) for k in ("backend", "seed", "noise", "goal_distribution",
                                                           "behaviour_mix", "build_seconds")}},
        "max_epochs": config.max_epochs,
        "batches_per_epoch": config.batches_per_epoch,
        "patience": config.patience,
        "minutes_per_run": config.minutes_per_run,
        "seeds": list(config.seeds),
        "epochs": {a: [r.fit.epochs for r in runs if r.architecture == a] for a in config.architectures},
        "batches": {a: [r.fit.batches for r in runs if r.architecture == a] for a in config.architectures},
        "seconds_per_run": {a: [round(r.fit.seconds + r.eval_seconds, 1) for r in runs if r.architecture == a]
                            for a in config.architectures},
        "total_seconds": round(time.perf_counter() - start, 1),
        "threads": torch.get_num_threads(),
        "machine_load": {"cpus": os.cpu_count(), "loadavg_before": [round(x, 2) for x in load_before],
                         "loadavg_after": [round(x, 2) for x in os.getloadavg()]},
        "std": "population std (ddof=0) over seeds",
        "protocol": "train on s_T of train-goal episodes with train descriptions; test on s_t (t uniform in 1..T) "
                    "of held-out episodes, labels for G_train and G_test by the observation oracle; macro-F1",
        "far_shuffle_slots": config.far_shuffle_slots,
        "encoder": config.encoder,
        "or_net": "given module" if or_module is not None else config.or_net,
        "restarts": config.restarts,
        "restart_below": config.restart_below,
        "restart_architectures": list(config.restart_architectures) if config.restarts else [],
        "runs": [run_record(r) for r in runs],
        **(extra_budget or {}),
    }
    return summarise(runs, budget)


def plot_table(table: dict[str, Any], path: Path | str) -> Path:
    """Bar chart of MAR vs FAR (F1 train, test and per type) with the paper's Table 3 marked; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = ["f1_train", "f1_test", *TYPE_NAMES]
    labels = ["train", "test", *TYPE_NAMES]
    archs = [a.value for a in RewardArchitecture if a.value in table]
    colors = {"mar": "tab:blue", "far": "tab:orange"}
    width = 0.8 / max(1, len(archs))
    fig, ax = plt.subplots(figsize=(9, 4.2))
    x = np.arange(len(groups))
    for i, arch in enumerate(archs):
        cells = [table[arch][g] if g in ("f1_train", "f1_test") else table[arch]["by_type"][g] for g in groups]
        means = [c["mean"] if c["mean"] is not None else np.nan for c in cells]
        stds = [c["std"] if c["std"] is not None else 0.0 for c in cells]
        offset = (i - (len(archs) - 1) / 2) * width
        ax.bar(x + offset, means, width, yerr=stds, capsize=3, color=colors.get(arch), label=arch.upper())
        for j, key in enumerate(("f1_train", "f1_test")):
            mean, std = PAPER[arch][key]
            ax.errorbar(x[j] + offset, mean, yerr=std, fmt="k*", markersize=10, capsize=3,
                        label="paper (Table 3)" if i == 0 and j == 0 else None)
    ax.set_xticks(x, labels)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("F1 (macro over goals)")
    budget = table.get("budget", {})
    ax.set_title(f"Reward function: MAR vs FAR ({budget.get('dataset', {}).get('trajectories', '?')} trajectories, "
                 f"{len(budget.get('seeds', []))} seed(s))")
    ax.legend(loc="upper center")  # over type 2, which neither architecture learns (a word never heard)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
