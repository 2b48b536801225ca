"""Offline trajectory datasets for the reward function (docs/evaluation.md, Reward F1): scripted-expert rollouts
labelled by the social partner, built batched over arenas in either backend, saved as compressed numpy with a JSON
manifest.

Each trajectory is an episode of T steps (T + 1 states ``s_0 … s_T``). To keep files small, states are not stored
as (N, T + 1, 240) arrays but rebuilt exactly from what changes: the first frame ``o_0`` (120) and, per step, the
15 dynamic fields of ``o_t`` (agent x, y, gripper; per object x, y, size, held), since ``s_t = [o_t, o_t − o_0]``
and every other field of ``o_t`` (type one-hot, RGB) is fixed within an episode. The final state's descriptions
come from the social partner (``Playground.describe``); labels of intermediate states come from the observation
oracle, which judges states exactly as the social partner does.

Behaviours (per episode, drawn with the probabilities of :class:`BehaviourMix`), so that negatives are realistic:

- ``expert``: the scene is organised for the goal and the noisy scripted expert pursues it;
- ``other_goal``: the scene is organised for the goal, the expert pursues another random goal;
- ``interrupted``: the expert pursues the goal until a random step, then acts at random (often not reaching it);
- ``random``: uniform random actions from the start.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal

import numpy as np

from grammar.split import make_split
from imagine_phys.envs.obs_oracle import ObservationOracle
from imagine_phys.envs.observation import BODY_SIZE, HELD_INDEX, POS_SLICE, SIZE_INDEX, frame_size, object_offset
from imagine_phys.envs.playground import Playground
from imagine_phys.envs.registry import EPISODE_STEPS
from imagine_phys.expert import ScriptedExpert

FORMAT_VERSION = 1
MODES: tuple[str, ...] = ("expert", "other_goal", "interrupted", "random")
EXPERT, OTHER_GOAL, INTERRUPTED, RANDOM = range(len(MODES))
NUM_OBJECTS = 3
FRAME_DIM = frame_size(NUM_OBJECTS)  # 120
STATE_DIM = 2 * FRAME_DIM  # 240


def dynamic_columns(num_objects: int = NUM_OBJECTS) -> np.ndarray:
    """Columns of ``o_t`` that change within an episode: body (3), then per object x, y, size, held (15 for K = 3)."""
    cols = list(range(BODY_SIZE))
    for slot in range(num_objects):
        base = object_offset(slot)
        cols += [base + POS_SLICE.start, base + POS_SLICE.start + 1, base + SIZE_INDEX, base + HELD_INDEX]
    return np.array(cols, dtype=np.int64)


DYNAMIC_COLUMNS = dynamic_columns()


@dataclass(frozen=True)
class BehaviourMix:
    """Probabilities of the episode behaviours (normalised; see the module docstring)."""

    expert: float = 0.6
    other_goal: float = 0.15
    interrupted: float = 0.15
    random: float = 0.1

    def probabilities(self) -> np.ndarray:
        """(4,) probabilities in ``MODES`` order."""
        p = np.array([self.expert, self.other_goal, self.interrupted, self.random], dtype=np.float64)
        if (p < 0).any() or p.sum() <= 0:
            raise ValueError(f"behaviour probabilities must be non-negative with a positive sum, got {p.tolist()}")
        return p / p.sum()


@dataclass(frozen=True)
class DatasetConfig:
    """What to roll out."""

    trajectories: int = 50_000
    """Number of episodes."""
    backend: str = "kinematic"
    """``"kinematic"`` or ``"physics"``."""
    seed: int = 0
    """Seed of every draw (goals, behaviours, scenes, noise, random actions)."""
    noise: float = 0.3
    """Standard deviation of the Gaussian noise on the expert's moves."""
    goal_set: Literal["all", "train"] = "all"
    """Goals are uniform over G_A (``"all"``: train and test goals) or over G_train only."""
    mix: BehaviourMix = field(default_factory=BehaviourMix)
    """Behaviour probabilities."""
    arenas: int = 500
    """Arenas stepped at once."""
    episode_steps: int = EPISODE_STEPS
    """Steps per episode T."""
    shuffle_slots: bool = False
    """Shuffle object slots of organised scenes (default: the goal object is slot 0, as in the original)."""


@dataclass(frozen=True, eq=False)
class TrajectoryDataset:
    """Trajectories as compact arrays; :meth:`states` rebuilds (…, 240) float32 states exactly."""

    goals: tuple[str, ...]
    """Label columns: G_train then G_test (split order)."""
    initial: np.ndarray
    """(N, 120) float32 first frame ``o_0``."""
    dynamic: np.ndarray
    """(N, T + 1, 15) float32 dynamic fields of ``o_t`` (``DYNAMIC_COLUMNS``)."""
    goal: np.ndarray
    """(N,) int16: column of the goal the scene was organised for."""
    pursued: np.ndarray
    """(N,) int16: column of the goal the expert pursued (−1: random actions throughout)."""
    mode: np.ndarray
    """(N,) int8 behaviour (index into ``MODES``)."""
    switch_step: np.ndarray
    """(N,) int16: first step with random actions (T: never; 0 for ``random``)."""
    final_said: np.ndarray
    """(N, G) bool: the social partner said goal column g of the final state s_T (train and test sets)."""
    manifest: dict[str, Any]
    """Backend, seed, count, noise, goal distribution, creation time, format version, build time."""

    def __len__(self) -> int:
        return len(self.initial)

    @property
    def episode_steps(self) -> int:
        """T (states per episode: T + 1)."""
        return self.dynamic.shape[1] - 1

    def column(self, goal: str) -> int:
        """Column of a goal string in ``goals``."""
        return self.goals.index(goal)

    def states(self, episodes: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """(M, 240) float32 states ``s_t`` of ``episodes[i]`` at ``steps[i]``, identical to the env's observations."""
        episodes, steps = np.asarray(episodes, dtype=np.int64), np.asarray(steps, dtype=np.int64)
        o0 = self.initial[episodes]
        frame = o0.copy()
        frame[:, DYNAMIC_COLUMNS] = self.dynamic[episodes, steps]
        out = np.empty((len(episodes), STATE_DIM), dtype=np.float32)
        out[:, :FRAME_DIM] = frame
        np.subtract(frame, o0, out=out[:, FRAME_DIM:])
        return out

    def trajectory_states(self, episodes: np.ndarray) -> np.ndarray:
        """(M, T + 1, 240) float32: every state of each episode."""
        episodes = np.asarray(episodes, dtype=np.int64)
        t1 = self.episode_steps + 1
        flat = self.states(np.repeat(episodes, t1), np.tile(np.arange(t1), len(episodes)))
        return flat.reshape(len(episodes), t1, STATE_DIM)

    def final_states(self, episodes: np.ndarray | None = None) -> np.ndarray:
        """(M, 240) float32 final states s_T (all episodes by default)."""
        episodes = np.arange(len(self)) if episodes is None else np.asarray(episodes, dtype=np.int64)
        return self.states(episodes, np.full(len(episodes), self.episode_steps))

    def labels(
        self, episodes: np.ndarray, steps: np.ndarray, goals: tuple[str, ...] | list[str] | None = None,
        oracle: ObservationOracle | None = None,
    ) -> np.ndarray:
        """(M, G) bool: would the social partner say each goal (default: ``self.goals``) of each state."""
        oracle = oracle or ObservationOracle()
        return oracle.all_pairs(self.states(episodes, steps), list(self.goals if goals is None else goals))

    def said(self, episode: int, which: Literal["train", "test", "all"] = "all") -> list[str]:
        """The goals the social partner said of an episode's final state (train set, test set or both)."""
        n_train = len(make_split().train)
        cols = np.flatnonzero(self.final_said[episode])
        if which == "train":
            cols = cols[cols < n_train]
        elif which == "test":
            cols = cols[cols >= n_train]
        return [self.goals[c] for c in cols]


@dataclass
class _Chunk:
    """The arrays of one batch of episodes (and, on request, their full states)."""

    initial: np.ndarray
    dynamic: np.ndarray
    goal: np.ndarray
    pursued: np.ndarray
    mode: np.ndarray
    switch_step: np.ndarray
    final_said: np.ndarray
    full_states: np.ndarray | None = None




def rollout_chunk(
    playground: Playground, expert: ScriptedExpert, rng: np.random.Generator, config: DatasetConfig,
    goals: tuple[str, ...], record_states: bool = False,
) -> _Chunk:
    """Roll out one episode in every arena of ``playground`` (all draws from ``rng``) and label the final states."""
    n, t_max = playground.num_arenas, config.episode_steps
    split = make_split()
    pool = len(split.train) if config.goal_set == "train" else len(goals)
    goal = rng.integers(pool, size=n)
    mode = rng.choice(len(MODES), size=n, p=config.mix.probabilities())
    other = rng.integers(pool - 1, size=n)
    other += other >= goal  # a goal other than the organised one
    pursued = np.where(mode == OTHER_GOAL, other, np.where(mode == RANDOM, -1, goal))
    switch = np.where(mode == INTERRUPTED, rng.integers(1, t_max, size=n), np.where(mode == RANDOM, 0, t_max))
    ids = np.arange(n)
    playground.reset_arenas(
        ids, rng, [goals[p] if p >= 0 else None for p in pursued], organise_for=[goals[g] for g in goal]
    )
    obs = playground.observation()
    initial = obs[:, :FRAME_DIM].copy()
    dynamic = np.empty((n, t_max + 1, len(DYNAMIC_COLUMNS)), dtype=np.float32)
    dynamic[:, 0] = obs[:, DYNAMIC_COLUMNS]
    full = np.empty((n, t_max + 1, STATE_DIM), dtype=np.float32) if record_states else None
    if full is not None:
        full[:, 0] = obs
    for t in range(t_max):
        actions = expert.act(playground, rng)
        random_rows = t >= switch
        if random_rows.any():
            actions[random_rows] = rng.uniform(-1.0, 1.0, size=(int(random_rows.sum()), 3))
        playground.step(actions)
        obs = playground.observation()
        dynamic[:, t + 1] = obs[:, DYNAMIC_COLUMNS]
        if full is not None:
            full[:, t + 1] = obs
    column = {g: i for i, g in enumerate(goals)}
    final_said = np.zeros((n, len(goals)), dtype=bool)
    for i, said in enumerate(playground.describe(ids)):
        final_said[i, [column[g] for g in (*said["train"], *said["test"])]] = True
    return _Chunk(initial, dynamic, goal.astype(np.int16), pursued.astype(np.int16), mode.astype(np.int8),
                  switch.astype(np.int16), final_said, full)


def build_dataset(config: DatasetConfig = DatasetConfig()) -> TrajectoryDataset:
    """Roll out ``config.trajectories`` episodes, ``config.arenas`` at a time, deterministically given the seed."""
    if config.trajectories <= 0 or config.arenas <= 0:
        raise ValueError("trajectories and arenas must be positive")
    start = time.perf_counter()
    split = make_split()
    goals = (*split.train, *split.test)
    rng = np.random.default_rng(config.seed)
    arenas = min(config.arenas, config.trajectories)
    playground = Playground(arenas, backend=config.backend, shuffle_slots=config.shuffle_slots)
    expert = ScriptedExpert(noise=config.noise)  # it takes the contact margin from the backend
    chunks: list[_Chunk] = []
    done = 0
    while done < config.trajectories:
        chunks.append(rollout_chunk(playground, expert, rng, config, goals))
        done += arenas
    keep = config.trajectories
    arrays = {
        name: np.concatenate([getattr(c, name) for c in chunks])[:keep]
        for name in ("initial", "dynamic", "goal", "pursued", "mode", "switch_step", "final_said")
    }
    manifest = {
        "format_version": FORMAT_VERSION,
        "backend": config.backend,
        "seed": config.seed,
        "count": keep,
        "noise": config.noise,
        "goal_distribution": "uniform over G_A (train and test goals)" if config.goal_set == "all"
        else "uniform over G_train",
        "behaviour_mix": asdict(config.mix),
        "arenas": arenas,
        "episode_steps": config.episode_steps,
        "shuffle_slots": config.shuffle_slots,
        "num_goals": len(goals),
        "num_train_goals": len(split.train),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "build_seconds": round(time.perf_counter() - start, 3),
    }
    return TrajectoryDataset(goals=goals, manifest=manifest, **arrays)


def manifest_path(path: Path | str) -> Path:
    """The JSON manifest beside a dataset file: ``x.npz`` → ``x.json``."""
    return Path(path).with_suffix(".json")


def save_dataset(dataset: TrajectoryDataset, path: Path | str) -> Path:
    """Write ``path`` (.npz, compressed) and its JSON manifest beside it; returns the .npz path."""
    path = Path(path).with_suffix(".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    manifest = {**dataset.manifest, "goals_file": path.name}
    np.savez_compressed(
        path, initial=dataset.initial, dynamic=dataset.dynamic, goal=dataset.goal, pursued=dataset.pursued,
        mode=dataset.mode, switch_step=dataset.switch_step, final_said=np.packbits(dataset.final_said, axis=1),
        goals=np.array(dataset.goals), manifest=np.array(json.dumps(manifest)),
    )
    manifest_path(path).write_text(json.dumps(manifest, indent=2) + "\n")
    return path


def load_dataset(path: Path | str) -> TrajectoryDataset:
    """Read a dataset written by :func:`save_dataset` (checks the format version and the array shapes)."""
    with np.load(Path(path).with_suffix(".npz"), allow_pickle=False) as data:
        manifest = json.loads(str(data["manifest"]))
        if manifest.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"dataset format {manifest.get('format_version')} != supported {FORMAT_VERSION}")
        goals = tuple(str(g) for g in data["goals"])
        final_said = np.unpackbits(data["final_said"], axis=1, count=len(goals)).astype(bool)
        dataset = TrajectoryDataset(
            goals=goals, initial=data["initial"], dynamic=data["dynamic"], goal=data["goal"], pursued=data["pursued"],
            mode=data["mode"], switch_step=data["switch_step"], final_said=final_said, manifest=manifest,
        )
    n = manifest["count"]
    if len(dataset) != n or dataset.dynamic.shape[0] != n or final_said.shape != (n, len(goals)):
        raise ValueError("dataset arrays do not match the manifest's count")
    return dataset


def default_path(config: DatasetConfig, root: Path | str = "data") -> Path:
    """``data/reward_<backend>_<N>_s<seed>.npz`` (other settings are in the manifest)."""
    return Path(root) / f"reward_{config.backend}_{config.trajectories}_s{config.seed}.npz"


def load_or_build(config: DatasetConfig, path: Path | str | None = None) -> tuple[TrajectoryDataset, bool]:
    """The dataset at ``path`` (default :func:`default_path`) if its manifest matches ``config``, else a fresh build
    saved there; returns (dataset, built)."""
    path = Path(path) if path is not None else default_path(config)
    if path.exists() and manifest_path(path).exists():
        manifest = json.loads(manifest_path(path).read_text())
        if _matches(manifest, config):
            return load_dataset(path), False
    dataset = build_dataset(config)
    save_dataset(dataset, path)
    return dataset, True


def _matches(manifest: dict[str, Any], config: DatasetConfig) -> bool:
    """Whether a manifest was written for this configuration."""
    wanted = {
        "format_version": FORMAT_VERSION, "backend": config.backend, "seed": config.seed,
        "count": config.trajectories, "noise": config.noise, "behaviour_mix": asdict(config.mix),
        "arenas": min(config.arenas, config.trajectories), "episode_steps": config.episode_steps,
        "shuffle_slots": config.shuffle_slots,
    }
    same_goals = manifest.get("goal_distribution", "").endswith("G_train") == (config.goal_set == "train")
    return same_goals and all(manifest.get(k) == v for k, v in wanted.items())
