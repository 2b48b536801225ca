"""Native gymnasium vector env: N Playground arenas stepped as array operations (no Python loop over arenas)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.envs.backend import Backend
from imagine_phys.envs.observation import OBS_BOUND
from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.playground import Playground, check_options
from imagine_phys.envs.registry import EPISODE_STEPS
from imagine_phys.scene.model import SceneBatch, SceneConfig

#: ``autoreset_goals(ids, rng) -> goals``: the goals (or ``None``) of arenas ``ids`` that autoreset now.
GoalCallback = Callable[[np.ndarray, np.random.Generator], Sequence[str | None]]
VECTOR_RESET_OPTIONS = ("goal", "goals", "scene", "scenes", "organise_for", "reset_mask")


def _per_arena(options: Any, single: str, many: str, n: int) -> list[Any] | None:
    if single in options and many in options:
        raise ValueError(f"give either {single!r} or {many!r}, not both")
    if many in options:
        values = list(options[many])
        if len(values) != n:
            raise ValueError(f"{many!r} must have one entry per arena being reset ({n}), got {len(values)}")
        return values
    return [options[single]] * n if options.get(single) is not None else None


class PlaygroundVectorEnv(VectorEnv):
    """N Playground arenas in one array program (``gymnasium.make_vec(..., num_envs=N)``).

    Steps, rewards, observations and descriptions follow exactly the single env (both wrap :class:`Playground`).

    **Reset options** (per arena lists have one entry per arena being reset): ``goal`` (one goal for all) or
    ``goals`` (``None`` entries: random scene, no goal); ``organise_for`` (words, str or list) to organise scenes
    for imagined goals; ``scene`` (one scene for all) or ``scenes`` (``None`` entries: organised); ``reset_mask``
    (N,) bool to reset only some arenas. ``seed`` is an int (one generator draws every arena's scene).

    **Autoreset** is ``AutoresetMode.SAME_STEP``: on the step an arena reaches ``max_episode_steps`` it is reset at
    once; the returned obs is the new episode's first; ``info["final_obs"]`` (N, 240) float32 holds the last obs
    (rows valid where ``info["_final_obs"]``); ``info["descriptions"]`` is an (N,) object array holding, for each
    arena that ended, ``{"train": [...], "test": [...], "extra": [...]}`` (sorted lists) and ``None`` elsewhere,
    with the mask ``info["_descriptions"]``. These keys appear only on steps where some arena ended. The reward of
    the final step is that of the final state. The new episode's goal is given by ``autoreset_goals``: ``"same"``
    (default: the arena's previous goal, scene re-organised for it; explicit scenes are not reused), ``"random"``
    (random scene, no goal) or a callable ``(ids, rng) -> goals``.

    **Info** on every reset and step: ``info["is_success"]`` (N,) bool (the active goal holds; equals
    ``reward == 1``) and ``info["goal"]`` (N,) object (the active goal string, ``None`` without one), with
    all-True masks ``_is_success`` / ``_goal``; on a step they describe the state the step reached, so an arena
    that ended reports its final state and the goal of the episode that ended.

    **Episode length**: ``max_episode_steps`` (``gym.make_vec(id, num_envs=N, max_episode_steps=T)``, default 50).

    **Threads** (physics backend): ``physics=PhysicsConfig(threads=T)`` steps the arenas' Spaces (blocks of
    ``arenas_per_space``) on T threads, with the same results as one; ``close()`` stops the threads.
    """

    # Typed as gymnasium's base class declares it (not ClassVar, which mypy rejects as an override).
    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        backend: str = "kinematic",
        physics: PhysicsConfig | None = None,
        *,
        max_episode_steps: int = EPISODE_STEPS,
        autoreset_goals: str | GoalCallback = "same",
        scene_config: SceneConfig | None = None,
        shuffle_slots: bool = False,
        vocabulary: Vocabulary = DEFAULT_VOCABULARY,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (use the recorder layer)")
        if not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be a positive int, got {max_episode_steps!r}")
        if not callable(autoreset_goals) and autoreset_goals not in ("same", "random"):
            raise ValueError(f"autoreset_goals must be 'same', 'random' or a callable, got {autoreset_goals!r}")
        self.playground = Playground(
            num_envs, backend=backend, physics=physics, scene_config=scene_config, shuffle_slots=shuffle_slots,
            vocabulary=vocabulary,
        )
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.autoreset_goals = autoreset_goals
        self.render_mode = render_mode
        size = self.playground.observation_size
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(size,), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._all = np.arange(num_envs)
        self._terminated = np.zeros(num_envs, dtype=bool)
        self._needs_reset = True

    @property
    def backend(self) -> Backend:
        return self.playground.backend

    @property
    def scene(self) -> SceneBatch:
        return self.playground.scene

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise TypeError(f"seed must be an int or None (one generator draws every arena), got {seed!r}")
        opts = check_options(options, VECTOR_RESET_OPTIONS)
        ids = self._all
        if opts.get("reset_mask") is not None:
            mask = np.asarray(opts["reset_mask"], dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"reset_mask must have shape ({self.num_envs},), got {mask.shape}")
            ids = np.flatnonzero(mask)
        m = len(ids)
        goals = _per_arena(opts, "goal", "goals", m)
        organise = opts.get("organise_for")
        if organise is not None:
            organise = [organise] * m if isinstance(organise, str) else list(organise)
            if len(organise) != m:
                raise ValueError(f"'organise_for' must have one entry per arena being reset ({m}), got {len(organise)}")
        scenes = _per_arena(opts, "scene", "scenes", m)
        plan = self.playground.plan_reset(m, goals, organise, scenes)  # every option checked before any change
        super().reset(seed=None if seed is None else int(seed))
        self.playground.reset_encoded(ids, self.np_random, plan.goal_rows, plan.templates, plan.fixed)
        self._needs_reset = False
        pg = self.playground
        return pg.observation(), self._goal_info(pg.satisfied())

    def _goal_info(self, success: np.ndarray) -> dict[str, Any]:
        """``is_success`` (N,) bool and ``goal`` (N,) object (goal string or ``None``), with all-True masks."""
        n = self.num_envs
        return {"is_success": success, "_is_success": np.ones(n, dtype=bool),
                "goal": self.playground.goal_names(), "_goal": np.ones(n, dtype=bool)}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        pg = self.playground
        success = pg.step(actions).copy()
        rewards = success.astype(np.float64)
        truncated = pg.steps >= self.max_episode_steps
        info = self._goal_info(success)  # of the step taken: an arena that ended reports its final state's
        if truncated.any():
            ids = np.flatnonzero(truncated)
            descriptions = np.full(self.num_envs, None, dtype=object)
            for i, said in zip(ids.tolist(), pg.describe(ids), strict=True):
                descriptions[i] = said
            info.update({"final_obs": pg.observation(), "_final_obs": truncated.copy(),
                         "descriptions": descriptions, "_descriptions": truncated.copy()})
            self._autoreset(ids)
        return pg.observation(), rewards, self._terminated.copy(), truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the backend's worker threads, if it has any (the physics backend with ``PhysicsConfig.threads``
        > 1 and several Spaces)."""
        close = getattr(self.playground.backend, "close", None)
        if callable(close):
            close()

    def _autoreset(self, ids: np.ndarray) -> None:
        pg, rng = self.playground, self.np_random
        if self.autoreset_goals == "same":
            pg.reset_encoded(ids, rng, pg.goals.row[ids], pg.templates[ids])
        elif self.autoreset_goals == "random":
            random_scene = np.full(len(ids), pg.partner.template(None), dtype=np.int64)
            pg.reset_encoded(ids, rng, np.full(len(ids), -1, dtype=np.int64), random_scene)
        else:
            pg.reset_arenas(ids, rng, list(self.autoreset_goals(ids, rng)))  # type: ignore[operator]
