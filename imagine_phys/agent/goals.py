"""Goal memory and goal sampler of the IMAGINE agent
(docs/agent.md, Goal sampling; docs/training.md, Imagination onset).

:class:`GoalMemory` keeps the known goals (heard from the social partner) and the imagined ones, with the episode
count at which each was first heard or first imagined. The imaginer is any callable from the known goals (in
discovery order) to imagined goals — the grammar's CGH or a variant, supplied by the caller. It runs at the onset
and again whenever the known set has grown; an imagined goal becomes known (and leaves the imagined list) once the
social partner says it.

:class:`GoalSampler` picks the goal of each new episode: a random N(0, I) embedding (and a random scene) while
nothing is known; afterwards uniform over known goals or, once imagination is on, with probability 0.5 uniform over
imagined goals. Both objects have a JSON-friendly ``state_dict`` for checkpoints.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

#: Known goals (discovery order) → imagined goals.
Imaginer = Callable[[Sequence[str]], Iterable[str]]


@dataclass(frozen=True)
class GoalConfig:
    """Goal sampling and imagination schedule."""

    imagination_from_epoch: int | None = None
    """Epoch at which imagination starts; None = never (the paper's early onset is 10)."""
    imagined_probability: float = 0.5
    """Once imagination is on (and something is imagined), probability of targeting an imagined goal."""
    episodes_per_epoch: int = 600
    """Episodes per epoch (turns the onset epoch into an episode count)."""
    embedding_dim: int = 100
    """Size of the random goal embeddings used before any goal is known."""


NEVER = GoalConfig()
EARLY_IMAGINATION = GoalConfig(imagination_from_epoch=10)


class GoalMemory:
    """Known and imagined goals with their discovery times (episode counts)."""

    def __init__(self, config: GoalConfig = NEVER, imaginer: Imaginer | None = None) -> None:
        if config.imagination_from_epoch is not None and imaginer is None:
            raise ValueError("imagination has an onset but no imaginer was given")
        self.config = config
        self.imaginer = imaginer
        self._known: dict[str, int] = {}
        self._imagined: dict[str, None] = {}
        self._imagined_at: dict[str, int] = {}
        self._imagined_for: int | None = None  # number of known goals at the last imagination run

    @property
    def known(self) -> tuple[str, ...]:
        """Known goals in discovery order."""
        return tuple(self._known)

    @property
    def imagined(self) -> tuple[str, ...]:
        """Currently imagined (and not yet known) goals, in the imaginer's order."""
        return tuple(self._imagined)

    @property
    def discovered_at(self) -> Mapping[str, int]:
        """Episode count at which each known goal was first heard."""
        return dict(self._known)

    @property
    def imagined_at(self) -> Mapping[str, int]:
        """Episode count at which each goal was first imagined (kept after it becomes known)."""
        return dict(self._imagined_at)

    def is_known(self, goal: str) -> bool:
        """Whether the social partner has said ``goal``."""
        return goal in self._known

    def imagination_active(self, episode: int) -> bool:
        """Whether imagination is on at episode count ``episode``."""
        onset = self.config.imagination_from_epoch
        return onset is not None and episode >= onset * self.config.episodes_per_epoch

    def observe(self, descriptions: Iterable[str], episode: int) -> list[str]:
        """Record goals the social partner said at ``episode``; returns the newly known ones (re-flags imagined)."""
        new = []
        for goal in descriptions:
            if goal not in self._known:
                self._known[goal] = episode
                self._imagined.pop(goal, None)
                new.append(goal)
        return new

    def update_imagination(self, episode: int) -> list[str]:
        """Run the imaginer if imagination is on and the known set grew since its last run; returns new goals."""
        if not self.imagination_active(episode) or self._imagined_for == len(self._known):
            return []
        assert self.imaginer is not None
        produced = dict.fromkeys(g for g in self.imaginer(self.known) if g not in self._known)
        new = [g for g in produced if g not in self._imagined]
        self._imagined = produced
        for goal in new:
            self._imagined_at.setdefault(goal, episode)
        self._imagined_for = len(self._known)
        return new

    def state_dict(self) -> dict[str, Any]:
        """JSON-friendly state (the imaginer and config are not included)."""
        return {
            "known": dict(self._known),
            "imagined": list(self._imagined),
            "imagined_at": dict(self._imagined_at),
            "imagined_for": self._imagined_for,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self._known = {str(k): int(v) for k, v in state["known"].items()}
        self._imagined = dict.fromkeys(state["imagined"])
        self._imagined_at = {str(k): int(v) for k, v in state["imagined_at"].items()}
        self._imagined_for = state["imagined_for"]


class GoalDraw(NamedTuple):
    """Goals for a batch of new episodes."""

    goals: tuple[str | None, ...]
    """Goal string per episode; None = random goal (random embedding, random scene)."""
    imagined: np.ndarray
    """(n,) bool: the goal was drawn from the imagined goals."""
    random_embeddings: np.ndarray
    """(n, embedding_dim) float32: N(0, I) rows where the goal is None, zeros elsewhere."""


class GoalSampler:
    """Draws episode goals from a :class:`GoalMemory` with a seeded numpy Generator."""

    def __init__(self, config: GoalConfig = NEVER, seed: int | np.random.SeedSequence = 0) -> None:
        self.config = config
        self.rng = np.random.default_rng(seed)

    def sample(self, memory: GoalMemory, n: int, episode: int) -> GoalDraw:
        """Goals of ``n`` episodes starting at episode count ``episode``."""
        known, imagined = memory.known, memory.imagined
        embeddings = np.zeros((n, self.config.embedding_dim), dtype=np.float32)
        if not known:
            embeddings[:] = self.rng.standard_normal(embeddings.shape)
            return GoalDraw((None,) * n, np.zeros(n, dtype=bool), embeddings)
        use_imagined = memory.imagination_active(episode) and bool(imagined)
        from_imagined = (self.rng.random(n) < self.config.imagined_probability) & use_imagined
        known_pick = self.rng.integers(0, len(known), size=n)
        imagined_pick = self.rng.integers(0, max(len(imagined), 1), size=n)
        goals = tuple(
            imagined[j] if im else known[i]
            for i, j, im in zip(known_pick.tolist(), imagined_pick.tolist(), from_imagined.tolist(), strict=True)
        )
        return GoalDraw(goals, from_imagined, embeddings)

    def state_dict(self) -> dict[str, Any]:
        """The generator state (JSON-friendly)."""
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.rng.bit_generator.state = state["rng"]


__all__ = ["EARLY_IMAGINATION", "NEVER", "GoalConfig", "GoalDraw", "GoalMemory", "GoalSampler", "Imaginer"]
