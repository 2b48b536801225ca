"""Episode replay with a per-goal index (docs/agent.md, Replay): a FIFO ring of whole episodes in numpy arrays.

Each stored episode is listed under every goal its final state satisfies (the social partner's descriptions plus
imagined goals the learned reward judges reached; more can be added later). Sampling is stratified by goal: a goal
uniform among goals that currently have episodes, an episode uniform within that goal's list, a step t uniform in
0..T−1. When the ring overwrites an episode, its index entries are dropped.

Per goal the buffer keeps an array of member slots (swap-remove on eviction) and, lazily, a CSR view of all of them
(``flat``, ``start``, ``count``) rebuilt only after the index changed, so a batch is drawn with a few vectorised
numpy calls.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch

from imagine_phys.agent import episode_codec
from imagine_phys.envs.state_layout import STATE_DIM

EPISODE_STEPS = 50
ACTION_DIM = 3


@dataclass(frozen=True)
class ReplayConfig:
    """Size and shape of the episode replay."""

    capacity_episodes: int = 20_000
    """Episodes kept (FIFO); 20,000 × 50 steps = the original's 1e6 transitions."""
    steps: int = EPISODE_STEPS
    """Transitions per episode (T); observations hold T + 1 states."""
    obs_dim: int = STATE_DIM
    """State size (240)."""
    action_dim: int = ACTION_DIM
    """Action size (3)."""


class ReplaySample(NamedTuple):
    """A batch of transitions drawn by goal (numpy arrays, copies of the stored data)."""

    obs: np.ndarray
    """(B, obs_dim) s_t."""
    action: np.ndarray
    """(B, action_dim) a_t."""
    next_obs: np.ndarray
    """(B, obs_dim) s_{t+1}."""
    goal_ids: np.ndarray
    """(B,) int64 ids (see :attr:`EpisodeReplay.goal_names`) of the goal each transition was drawn under."""
    episode_ids: np.ndarray
    """(B,) int64 global episode ids (insertion counter)."""
    t: np.ndarray
    """(B,) int64 step index in 0..T−1."""


class EpisodeReplay:
    """FIFO ring of episodes with a per-goal index; see the module docstring."""

    def __init__(self, config: ReplayConfig = ReplayConfig()) -> None:
        if config.capacity_episodes < 1:
            raise ValueError(f"capacity_episodes must be ≥ 1, got {config.capacity_episodes}")
        self.config = config
        self._allocate()

    def _allocate(self) -> None:
        """Empty storage and index (preallocated; numpy's zeros are committed lazily by the OS)."""
        config = self.config
        e, t = config.capacity_episodes, config.steps
        self.obs = np.zeros((e, t + 1, config.obs_dim), dtype=np.float32)
        self.actions = np.zeros((e, t, config.action_dim), dtype=np.float32)
        self._episode_at = np.full(e, -1, dtype=np.int64)  # global episode id held by each slot, −1 = empty
        self._slot_goals: list[list[int]] = [[] for _ in range(e)]
        self._goal_names: list[str] = []
        self._goal_id: dict[str, int] = {}
        self._members: list[np.ndarray] = []  # per goal: slots, first _count[g] valid
        self._count: list[int] = []
        self._inserted = 0
        self._csr: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._draw: tuple[tuple[np.ndarray, ...], np.ndarray] | None = None  # (the CSR it was made from, per slot)

    # ------------------------------------------------------------------ bookkeeping
    def __len__(self) -> int:
        """Episodes currently stored."""
        return min(self._inserted, self.config.capacity_episodes)

    @property
    def num_transitions(self) -> int:
        """Transitions currently stored."""
        return len(self) * self.config.steps

    @property
    def episodes_inserted(self) -> int:
        """Episodes ever inserted (the next episode's global id)."""
        return self._inserted

    @property
    def goal_names(self) -> tuple[str, ...]:
        """Every goal ever indexed, by id (ids are stable; a goal may currently have no episodes)."""
        return tuple(self._goal_names)

    def goal_counts(self) -> dict[str, int]:
        """Number of stored episodes indexed under each goal that has any."""
        return {name: c for name, c in zip(self._goal_names, self._count, strict=True) if c}

    def goals_of(self, episode_id: int) -> list[str]:
        """Goals a stored episode is indexed under (KeyError if it was overwritten or never inserted)."""
        slot = self._slot_of(episode_id)
        return [self._goal_names[g] for g in self._slot_goals[slot]]

    def episodes_of(self, goal: str) -> np.ndarray:
        """Global ids of the stored episodes indexed under ``goal`` (empty if none)."""
        g = self._goal_id.get(goal)
        if g is None:
            return np.zeros(0, dtype=np.int64)
        return np.sort(self._episode_at[self._members[g][: self._count[g]]])

    def stored_episode_ids(self) -> np.ndarray:
        """Global ids of every stored episode, oldest first."""
        ids = self._episode_at[self._episode_at >= 0]
        return np.sort(ids)

    def final_obs(self, episode_ids: np.ndarray | Sequence[int]) -> np.ndarray:
        """(N, obs_dim) final states s_T of stored episodes (e.g. to judge newly imagined goals)."""
        ids = np.asarray(episode_ids, dtype=np.int64)
        slots = ids % self.config.capacity_episodes
        missing = (ids < 0) | (self._episode_at[slots] != ids)
        if missing.any():
            raise KeyError(f"episodes {ids[missing].tolist()[:5]} are not stored (overwritten or never inserted)")
        return self.obs[slots, -1]

    def _slot_of(self, episode_id: int) -> int:
        slot = episode_id % self.config.capacity_episodes
        if episode_id < 0 or self._episode_at[slot] != episode_id:
            raise KeyError(f"episode {episode_id} is not stored (overwritten or never inserted)")
        return slot

    def _intern(self, goal: str) -> int:
        g = self._goal_id.get(goal)
        if g is None:
            g = len(self._goal_names)
            self._goal_id[goal] = g
            self._goal_names.append(goal)
            self._members.append(np.empty(16, dtype=np.int64))
            self._count.append(0)
        return g

    def _link(self, slot: int, goal: str) -> bool:
        g = self._intern(goal)
        if g in self._slot_goals[slot]:
            return False
        self._slot_goals[slot].append(g)
        members, n = self._members[g], self._count[g]
        if n == members.shape[0]:
            members = np.concatenate([members, np.empty_like(members)])
            self._members[g] = members
        members[n] = slot
        self._count[g] = n + 1
        return True

    def _evict(self, slot: int) -> None:
        for g in self._slot_goals[slot]:
            members, n = self._members[g], self._count[g]
            pos = int(np.flatnonzero(members[:n] == slot)[0])
            members[pos] = members[n - 1]
            self._count[g] = n - 1
        self._slot_goals[slot] = []
        self._episode_at[slot] = -1

    # ------------------------------------------------------------------ writing
    def add_episodes(self, obs: np.ndarray, actions: np.ndarray, goals: Sequence[Iterable[str]]) -> np.ndarray:
        """Store N episodes — obs (N, T+1, obs_dim), actions (N, T, action_dim) — each indexed under its goals.

        Returns the (N,) global episode ids. Episodes past capacity overwrite the oldest ones (their index entries
        are dropped).
        """
        obs = np.asarray(obs, dtype=np.float32)
        actions = np.asarray(actions, dtype=np.float32)
        n, cfg = obs.shape[0], self.config
        if obs.shape[1:] != (cfg.steps + 1, cfg.obs_dim) or actions.shape != (n, cfg.steps, cfg.action_dim):
            raise ValueError(
                f"expected obs (N, {cfg.steps + 1}, {cfg.obs_dim}) and actions (N, {cfg.steps}, {cfg.action_dim}), "
                f"got {obs.shape} and {actions.shape}"
            )
        if len(goals) != n:
            raise ValueError(f"need one goal list per episode: {len(goals)} lists for {n} episodes")
        if n > cfg.capacity_episodes:
            raise ValueError(f"cannot insert {n} episodes at once into a ring of {cfg.capacity_episodes}")
        ids = np.arange(self._inserted, self._inserted + n, dtype=np.int64)
        slots = ids % cfg.capacity_episodes
        for slot in slots:
            if self._episode_at[slot] >= 0:
                self._evict(int(slot))
        self.obs[slots] = obs
        self.actions[slots] = actions
        self._episode_at[slots] = ids
        for slot, episode_goals in zip(slots, goals, strict=True):
            for goal in episode_goals:
                self._link(int(slot), goal)
        self._inserted += n
        self._csr = None
        return ids

    def add_goals(self, episode_ids: Iterable[int], goals: Iterable[str] | Sequence[Iterable[str]]) -> int:
        """Index stored episodes under more goals; returns the number of new (goal, episode) entries.

        ``goals`` is either one goal list applied to every episode, or one list per episode. Episodes that are no
        longer stored are skipped (they were overwritten since their id was handed out).
        """
        episode_ids = list(episode_ids)
        items = list(goals)
        per_episode = bool(items) and not isinstance(items[0], str)
        if per_episode and len(items) != len(episode_ids):
            raise ValueError(f"need one goal list per episode: {len(items)} lists for {len(episode_ids)} episodes")
        shared = [goal for goal in items if isinstance(goal, str)]
        added = 0
        for k, episode_id in enumerate(episode_ids):
            slot = int(episode_id) % self.config.capacity_episodes
            if episode_id < 0 or self._episode_at[slot] != episode_id:
                continue
            for goal in items[k] if per_episode else shared:
                added += self._link(slot, goal)
        if added:
            self._csr = None
        return added

    # ------------------------------------------------------------------ sampling
    def _index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """CSR view (flat slots, start, count, goals with episodes), rebuilt after any index change."""
        if self._csr is None:
            count = np.asarray(self._count, dtype=np.int64)
            start = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64) if count.size else count
            parts = [m[:c] for m, c in zip(self._members, self._count, strict=True)]
            flat = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
            self._csr = (flat, start, count, np.flatnonzero(count > 0))
        return self._csr

    def draw_probabilities(self, episode_ids: np.ndarray) -> np.ndarray:
        """(n,) probability that one :meth:`sample` row comes from each of these stored episodes (a goal uniform
        among goals with episodes, then an episode uniform in it: an episode of rare goals is drawn far more often);
        a given transition of it is drawn with this / ``steps``."""
        csr = self._index()
        if self._draw is None or self._draw[0] is not csr:
            flat, _, count, nonempty = csr
            per_goal = np.zeros(count.size)
            per_goal[nonempty] = 1.0 / (nonempty.size * count[nonempty])
            weights = np.repeat(per_goal, count)
            self._draw = (csr, np.bincount(flat, weights=weights, minlength=self.config.capacity_episodes))
        return self._draw[1][np.asarray(episode_ids, dtype=np.int64) % self.config.capacity_episodes]

    def goals_with_episodes(self) -> np.ndarray:
        """Ids of goals that currently index at least one stored episode."""
        return self._index()[3]

    def sample(self, batch_size: int, rng: np.random.Generator) -> ReplaySample:
        """Draw transitions: goal uniform among goals with episodes, episode uniform in it, t uniform."""
        flat, start, count, nonempty = self._index()
        if nonempty.size == 0:
            raise ValueError("no goal indexes any stored episode yet: nothing to sample")
        goal_ids = nonempty[rng.integers(0, nonempty.size, size=batch_size)]
        slots = flat[start[goal_ids] + rng.integers(0, count[goal_ids])]
        t = rng.integers(0, self.config.steps, size=batch_size)
        return ReplaySample(
            obs=self.obs[slots, t],
            action=self.actions[slots, t],
            next_obs=self.obs[slots, t + 1],
            goal_ids=goal_ids,
            episode_ids=self._episode_at[slots],
            t=t,
        )

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Stored episodes and index, enough to resume sampling bit-exactly, as compact CPU tensors.

        Only stored slots are kept; observations are packed losslessly by :mod:`episode_codec` (``o_t`` only, and
        constant columns once per episode); goal lists are CSR arrays. Tensors, not numpy arrays, because
        ``torch.save`` writes tensors as raw bytes but pickles numpy arrays through a slow, inflating text encoding.
        """
        used = np.flatnonzero(self._episode_at >= 0)
        packed = episode_codec.encode(self.obs, used)
        slot_goals = [self._slot_goals[s] for s in used]
        members = [m[:c] for m, c in zip(self._members, self._count, strict=True)]
        return {
            "format": 2,
            "config": self.config,
            "inserted": self._inserted,
            "slots": _tensor(used, np.int64),
            "obs": {k: v if isinstance(v, int) else _tensor(v) for k, v in packed.items()},
            "actions": _tensor(self.actions[used]),
            "episode_at": _tensor(self._episode_at[used]),
            "slot_goals": _csr(slot_goals),
            "goal_names": list(self._goal_names),
            "members": _csr(members),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict` (the config must match); also reads the first format (numpy arrays)."""
        if state["config"] != self.config:
            raise ValueError(f"replay config mismatch: {state['config']} vs {self.config}")
        state = {k: _numpy(v) for k, v in state.items()}  # tensors (on any device, e.g. map_location="cuda")
        self._allocate()
        slots = np.asarray(state["slots"], dtype=np.int64)
        if state.get("format", 1) == 1:
            self.obs[slots] = state["obs"]
            slot_goals, members = state["slot_goals"], state["members"]
        else:
            episode_codec.decode(state["obs"], self.obs, slots)
            slot_goals, members = _uncsr(state["slot_goals"]), _uncsr(state["members"])
        self.actions[slots] = np.asarray(state["actions"])
        self._episode_at[slots] = np.asarray(state["episode_at"])
        for slot, goal_list in zip(slots, slot_goals, strict=True):
            self._slot_goals[int(slot)] = [int(g) for g in goal_list]
        for name in state["goal_names"]:
            self._intern(name)
        for g, goal_members in enumerate(members):
            goal_members = np.asarray(goal_members, dtype=np.int64)
            self._members[g] = np.concatenate([goal_members, np.empty(max(16, goal_members.size), dtype=np.int64)])
            self._count[g] = goal_members.size
        self._inserted = int(state["inserted"])
        self._csr = None


def _tensor(values: np.ndarray, dtype: type | None = None) -> torch.Tensor:
    """A CPU tensor of ``values`` (optionally cast, which must be lossless), sharing its memory where no cast or
    copy is needed: callers pass fresh arrays (fancy-indexed or packed), never views of the live ring."""
    array = np.ascontiguousarray(values, dtype=dtype)
    if dtype is not None and not np.array_equal(array, values):
        raise ValueError(f"casting to {dtype} would change values")
    return torch.from_numpy(array)


def _numpy(value: Any) -> Any:
    """Tensors as numpy arrays (via the CPU), inside dicts too; anything else as it is."""
    if isinstance(value, torch.Tensor):
        return value.cpu().numpy()
    if isinstance(value, dict):
        return {k: _numpy(v) for k, v in value.items()}
    return value


def _csr(lists: Sequence[Sequence[int] | np.ndarray]) -> dict[str, torch.Tensor]:
    """Lists of small non-negative ints as one flat int32 tensor and per-list lengths."""
    lengths = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
    flat = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists]) if lists else np.zeros(0, np.int64)
    return {"flat": _tensor(flat, np.int32), "lengths": _tensor(lengths, np.int32)}


def _uncsr(packed: dict[str, Any]) -> list[np.ndarray]:
    """Inverse of :func:`_csr` (int64 arrays)."""
    flat = np.asarray(packed["flat"]).astype(np.int64)
    bounds = np.cumsum(np.asarray(packed["lengths"], dtype=np.int64))
    return np.split(flat, bounds[:-1]) if bounds.size else []
