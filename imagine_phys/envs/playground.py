"""The Playground: N arenas as arrays (``Playground``) and the gymnasium Env that is its N = 1 case.

One implementation of the rules serves both the single env and the native vector env (``vector.py``), so a
vector env of N arenas is N single envs by construction. Only the ``Backend`` protocol is used: the kinematic and
the physics backends plug in alike.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from grammar.descriptions import Outcome
from grammar.split import PAPER_SPLIT, SplitSpec
from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.envs.backend import Backend
from imagine_phys.envs.observation import OBS_BOUND, ObservationBuilder, frame_size
from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.registry import EPISODE_STEPS, make_backend
from imagine_phys.envs.render import Rasteriser, RenderConfig
from imagine_phys.envs.wrapper_stack import calling_wrappers, rearm_reset_check, time_limit
from imagine_phys.scene.goal_check import ActiveGoals, GoalTable
from imagine_phys.scene.model import SceneBatch, SceneConfig, scene_from_dicts
from imagine_phys.scene.social_partner import DescriptionLists, SocialPartner

SceneSpec = Sequence[Mapping[str, Any]]


@dataclass(frozen=True)
class ResetPlan:
    """A checked reset of M arenas: goal rows of ``Playground.goal_table``, organisation templates, exact scenes
    as (position in the reset ids, one-arena scene) pairs."""

    goal_rows: np.ndarray
    templates: np.ndarray
    fixed: tuple[tuple[int, SceneBatch], ...]


class Playground:
    """N arenas: scenes, backend, active goals, observations, rewards and descriptions, all as arrays."""

    def __init__(
        self,
        num_arenas: int,
        *,
        backend: str = "kinematic",
        physics: PhysicsConfig | None = None,
        scene_config: SceneConfig | None = None,
        shuffle_slots: bool = False,
        vocabulary: Vocabulary = DEFAULT_VOCABULARY,
        split: SplitSpec = PAPER_SPLIT,
    ) -> None:
        config = scene_config or SceneConfig()
        n, k = num_arenas, config.num_objects
        self.num_arenas, self.num_objects = n, k
        self.vocabulary, self.shuffle_slots = vocabulary, shuffle_slots
        self.backend: Backend = make_backend(backend, n, k, physics)
        self.backend_name = backend
        self.partner = SocialPartner(vocabulary, config, split)
        self.goal_table = GoalTable(vocabulary, self.partner.zones)
        self.goals = ActiveGoals(self.goal_table, n, k)
        self.scene = SceneBatch.empty(n, k)
        self.observer = ObservationBuilder(n, k, len(vocabulary.types_sorted))
        self.steps = np.zeros(n, dtype=np.int64)  # steps since each arena's reset
        self.templates = np.zeros(n, dtype=np.int64)  # organisation template of each arena's goal (for autoreset)
        self._action = np.zeros((n, 3))
        self._ones = np.ones(n, dtype=np.int64)
        self._goal_names: np.ndarray | None = None

    @property
    def observation_size(self) -> int:
        return 2 * frame_size(self.num_objects, len(self.vocabulary.types_sorted))

    def plan_reset(
        self,
        m: int,
        goals: Sequence[str | None] | None = None,
        organise_for: Sequence[str | None] | None = None,
        scenes: Sequence[SceneSpec | None] | None = None,
    ) -> ResetPlan:
        """Check and encode the options of a reset of ``m`` arenas, changing nothing (so a bad option leaves every
        arena as it was): goals (``None`` = no goal), organisation words (default: the goals), exact scenes."""
        goals = [None] * m if goals is None else list(goals)
        rows = self.goal_table.encode(goals)  # raises the grammar's GoalError (a ValueError)
        templates = self.partner.templates(goals if organise_for is None else list(organise_for))
        fixed = []
        for i, spec in enumerate([] if scenes is None else scenes):
            if spec is None:
                continue
            k = self.num_objects
            if isinstance(spec, Sequence) and not isinstance(spec, str) and len(spec) != k:
                raise ValueError(f"scene: exactly {k} objects are required (the Playground has {k} object slots), "
                                 f"got {len(spec)}")
            fixed.append((i, scene_from_dicts(spec, k, self.vocabulary)))
        return ResetPlan(rows, templates, tuple(fixed))

    def reset_arenas(
        self,
        ids: np.ndarray,
        rng: np.random.Generator,
        goals: Sequence[str | None] | None = None,
        organise_for: Sequence[str | None] | None = None,
        scenes: Sequence[SceneSpec | None] | None = None,
    ) -> None:
        """New episodes in arenas ``ids``: goals (``None`` = no goal), scenes organised for ``organise_for`` words
        (default: the goals), or set exactly by ``scenes`` entries. Raises before changing anything if one is bad."""
        plan = self.plan_reset(len(ids), goals, organise_for, scenes)
        self.reset_encoded(ids, rng, plan.goal_rows, plan.templates, plan.fixed)

    def reset_encoded(
        self, ids: np.ndarray, rng: np.random.Generator, goal_rows: np.ndarray, templates: np.ndarray,
        fixed: Sequence[tuple[int, SceneBatch]] = (),
    ) -> None:
        """``reset_arenas`` with goals already encoded (rows of ``goal_table``, ``partner`` templates): no Python
        work per arena, for autoresets. ``fixed`` pairs (position in ``ids``, one-arena scene) override scenes."""
        new = self.partner.organise(rng, templates, self.shuffle_slots)
        for i, scene in fixed:
            new.assign(np.array([i]), scene)
        self.scene.assign(ids, new)
        self.templates[ids] = templates
        self.steps[ids] = 0
        b = self.backend
        b.reset_arenas(ids, new.position, new.size, new.kind)
        self.goals.set(ids, goal_rows, new.type_id * len(self.vocabulary.colors) + new.color_id)
        self.observer.reset_arenas(ids, new.type_id, new.rgb, self._backend_state())

    def _backend_state(self) -> tuple[np.ndarray, ...]:
        b = self.backend
        return b.agent_pos, b.gripper_closed, b.obj_pos, b.obj_size, b.held

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Advance every arena with actions (N, 3); returns (N,) bool: is each arena's goal satisfied now.

        Raises ``ValueError`` for a wrong shape or a non-finite action; actions are clipped to [-1, 1].
        """
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self._action.shape:
            raise ValueError(f"actions must have shape {self._action.shape}, got {a.shape}")
        if not math.isfinite(a.sum()) and not np.isfinite(a).all():  # the sum is the fast test
            raise ValueError(f"actions must be finite, got {a.tolist() if a.size <= 12 else 'NaN or inf entries'}")
        np.minimum(a, 1.0, out=self._action)
        np.maximum(self._action, -1.0, out=self._action)
        b = self.backend
        b.step(self._action)
        self.steps += self._ones
        done = self.goals.satisfied(b.agent_pos, b.held, b.obj_size, self.scene.size)
        self.observer.update(*self._backend_state())
        return done

    def observation(self) -> np.ndarray:
        """A fresh (N, 240) float32 array: the observations of the current state."""
        return self.observer.observation()

    def describe(self, ids: np.ndarray) -> list[DescriptionLists]:
        """The social partner's descriptions of the current state of arenas ``ids`` (sorted lists per set)."""
        b = self.backend
        contacts = b.object_contacts()[ids]
        return self.partner.describe(self.scene.take(ids), b.agent_pos[ids], b.held[ids], b.obj_size[ids], contacts)

    def outcome(self, arena: int = 0) -> Outcome:
        """The symbolic outcome of arena ``arena``'s current state (``grammar.descriptions.Outcome``)."""
        b = self.backend
        return self.partner.outcome(self.scene, arena, b.agent_pos, b.held, b.obj_size, b.object_contacts())

    def goal(self, arena: int = 0) -> str | None:
        """The active goal string of an arena (``None`` without a goal)."""
        row = int(self.goals.row[arena])
        return None if row < 0 else self.goal_table.goals[row]

    def goal_names(self) -> np.ndarray:
        """(N,) object array: each arena's active goal string, ``None`` without a goal (a new array)."""
        table = self.goal_table.goals
        if self._goal_names is None or len(self._goal_names) != len(table) + 1:
            self._goal_names = np.array([*table, None], dtype=object)  # row -1 (no goal) picks the trailing None
        return self._goal_names[self.goals.row]

    def satisfied(self) -> np.ndarray:
        """(N,) bool: is each arena's active goal satisfied by its current state (a new array)."""
        b = self.backend
        return self.goals.satisfied(b.agent_pos, b.held, b.obj_size, self.scene.size).copy()


RESET_OPTIONS = ("goal", "scene", "organise_for")


def check_options(options: Mapping[str, Any] | None, allowed: Sequence[str]) -> Mapping[str, Any]:
    """The reset options, after checking every key is known (a typo must not silently give a random scene)."""
    options = options or {}
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"unknown reset options {unknown}: options are {', '.join(allowed)}")
    return options


#: Playback rate of ``render()`` frames (``RecordVideo``, notebooks): one frame per env step, 10 steps a second, so
#: a 50-step episode is a 5 s clip (the Playground has no physical clock of its own).
RENDER_FPS = 10


class PlaygroundEnv(gym.Env[np.ndarray, np.ndarray]):
    """The IMAGINE Playground: an agent in [−1.2, 1.2]² with a gripper and exactly 3 objects.

    ## Description
    One arena of :class:`Playground`. ``backend="kinematic"`` is the original's dynamics; ``"physics"`` the pymunk
    one (``physics=PhysicsConfig(...)``). ``env.unwrapped.playground`` exposes the scene (``scene``: types, colors,
    RGB, initial sizes and positions), the backend arrays (``backend``), the active goal and ``outcome()``.

    ## Observation
    240 float32 values ``[o_t, o_t − o_0]`` (see ``observation.py``); slot 0 is the goal object.

    ## Action
    ``Box(-1, 1, (3,))``: displacement ``0.15·a[0:2]``, gripper closed iff ``a[2] > 0``. Values are clipped;
    NaN/inf raise ``ValueError``.

    ## Rewards
    1.0 when the active goal is satisfied by the current state per the description rules, else 0.0 (always 0.0
    without a goal).

    ## Info
    Every ``reset`` and ``step``: ``info["goal"]`` (the active goal string, ``None`` without one) and
    ``info["is_success"]`` (bool: the active goal holds in the current state; the reward is 1.0 exactly then).
    On the last step of an episode also ``info["descriptions"] = {"train": [...], "test": [...], "extra": [...]}``
    (sorted lists: what the social partner says of the final state).

    ## Episode end
    Never terminated; truncated after ``max_episode_steps`` steps, the one knob: ``gym.make(id,
    max_episode_steps=T)`` (default 50) sets the ``TimeLimit`` and the env follows it, read from the ``TimeLimit``
    wrappers around it at each reset, so the descriptions come on whatever step ends the episode. Built directly,
    ``PlaygroundEnv(max_episode_steps=T)`` (default 50); a different ``TimeLimit`` around such an env is refused.

    ## Reset options
    ``{"goal": "Grasp red cat"}`` organises the scene for that goal and makes it active (invalid goals raise
    ``grammar.goals.GoalError``, a ``ValueError``); ``{"organise_for": "Grasp red blue thing"}`` organises for any
    words (imagined goals) without an active goal unless ``goal`` is also given; ``{"scene": [{"type", "rgb",
    "size", "position"}, ...]}`` sets the objects exactly (exactly 3 of them; the color name comes from the RGB;
    errors name the bad field). No option: a random scene and no goal. Every option is checked before anything
    changes: after a reset that raised, the env (and gymnasium's passive checker) take a later valid reset.

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns a (256, 256, 3) uint8 top view (``render.py``; size from
    ``render_config=RenderConfig(size=...)``), no display needed; ``metadata["render_fps"]`` is 10.
    """

    # Typed as gymnasium's base class declares it (not ClassVar, which mypy rejects as an override).
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}  # noqa: RUF012

    def __init__(
        self,
        backend: str = "kinematic",
        physics: PhysicsConfig | None = None,
        *,
        max_episode_steps: int | None = None,
        scene_config: SceneConfig | None = None,
        shuffle_slots: bool = False,
        vocabulary: Vocabulary = DEFAULT_VOCABULARY,
        render_mode: str | None = None,
        render_config: RenderConfig | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not supported: modes are None, "
                             f"{', '.join(self.metadata['render_modes'])}")
        if max_episode_steps is not None and (not isinstance(max_episode_steps, int) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be a positive int, got {max_episode_steps!r}")
        self.playground = Playground(
            1, backend=backend, physics=physics, scene_config=scene_config, shuffle_slots=shuffle_slots,
            vocabulary=vocabulary,
        )
        size = self.playground.observation_size
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(size,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.render_mode = render_mode
        self.render_config = render_config or RenderConfig()
        self._rasteriser: Rasteriser | None = None
        self._own_max_steps = max_episode_steps
        #: The current episode's length: the TimeLimit's found at reset, else the constructor's, else 50.
        self.max_episode_steps = max_episode_steps or EPISODE_STEPS
        self._ids = np.zeros(1, dtype=np.int64)
        self._t = 0
        self._needs_reset = True

    @property
    def scene(self) -> SceneBatch:
        """The scene at the start of the episode (one arena)."""
        return self.playground.scene

    @property
    def backend(self) -> Backend:
        return self.playground.backend

    @property
    def goal(self) -> str | None:
        return self.playground.goal(0)

    def outcome(self) -> Outcome:
        """The symbolic outcome of the current state."""
        return self.playground.outcome(0)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        wrappers = calling_wrappers(self)
        try:  # everything is checked before any state (the env's, its RNG, its wrappers') changes
            length = self._episode_length(wrappers)
            opts = check_options(options, RESET_OPTIONS)
            organise = [opts["organise_for"]] if opts.get("organise_for") is not None else None
            scenes = [opts["scene"]] if opts.get("scene") is not None else None
            plan = self.playground.plan_reset(1, [opts.get("goal")], organise, scenes)
            super().reset(seed=seed)
        except Exception:
            self._needs_reset = True
            rearm_reset_check(wrappers)
            raise
        self.max_episode_steps = length
        self.playground.reset_encoded(self._ids, self.np_random, plan.goal_rows, plan.templates, plan.fixed)
        self._t, self._needs_reset = 0, False
        info = {"goal": self.playground.goal(0), "is_success": bool(self.playground.satisfied()[0])}
        return self.playground.observation()[0], info

    def _episode_length(self, wrappers: list[gym.Wrapper]) -> int:
        """The length of the episode a reset starts: the ``TimeLimit``'s around the env, else the constructor's."""
        limit = time_limit(wrappers)
        own = self._own_max_steps
        if limit is None:
            return own or EPISODE_STEPS
        if own is not None and own != limit:
            raise ValueError(f"max_episode_steps={own} was given to the env but a TimeLimit around it ends episodes "
                             f"after {limit} steps: set the length once, e.g. gym.make(id, max_episode_steps=T)")
        return limit

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3,):
            raise ValueError(f"action must have shape (3,), got {a.shape}")
        success = bool(self.playground.step(a[None])[0])
        obs = self.playground.observation()[0]
        self._t += 1
        truncated = self._t >= self.max_episode_steps
        info: dict[str, Any] = {"goal": self.playground.goal(0), "is_success": success}
        if truncated:
            info["descriptions"] = self.playground.describe(self._ids)[0]
        return obs, 1.0 if success else 0.0, False, truncated, info

    def render(self) -> np.ndarray | None:
        """The current state as an (H, W, 3) uint8 frame with ``render_mode="rgb_array"``; ``None`` (and a warning)
        without a render mode, as gymnasium expects."""
        if self.render_mode is None:
            made = f'gym.make("{self.spec.id}", render_mode="rgb_array")' if self.spec is not None else \
                'PlaygroundEnv(render_mode="rgb_array")'
            gym.logger.warn(f"You are calling render method without specifying any render mode: use {made}")
            return None
        if self._rasteriser is None:
            self._rasteriser = Rasteriser(self.render_config, self.backend.arena_half_width)
        b = self.backend
        return self._rasteriser.frame(b.agent_pos[0], bool(b.gripper_closed[0]), b.obj_pos[0], b.obj_size[0],
                                      self.playground.scene.rgb[0], int(b.held[0]))

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_rasteriser"] = None  # rebuilt on the next render (its background is ~200 KB)
        return state
