"""The Playground: N arenas as arrays (``Playground``) and the gymnasium Env that is its N = 1 case.

One implementation of the rules serves both the single env and the native vector env (``vector.py``), so a
vector env of N arenas is N single envs by construction. Only the ``Backend`` protocol is used: the kinematic and
the physics backends plug in alike.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from grammar.descriptions import Outcome
from grammar.split import PAPER_SPLIT, SplitSpec
from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.envs.backend import Backend
from imagine_phys.envs.goal_check import ActiveGoals, GoalTable
from imagine_phys.envs.observation import OBS_BOUND, ObservationBuilder, frame_size
from imagine_phys.envs.registry import EPISODE_STEPS, make_backend
from imagine_phys.envs.scene import SceneBatch, SceneConfig, scene_from_dicts
from imagine_phys.social_partner import DescriptionLists, SocialPartner

SceneSpec = Sequence[Mapping[str, Any]]


class Playground:
    """N arenas: scenes, backend, active goals, observations, rewards and descriptions, all as arrays."""

    def __init__(
        self,
        num_arenas: int,
        *,
        backend: str = "kinematic",
        physics: Any = None,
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

    @property
    def observation_size(self) -> int:
        return 2 * frame_size(self.num_objects, len(self.vocabulary.types_sorted))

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
        m = len(ids)
        goals = [None] * m if goals is None else list(goals)
        rows = self.goal_table.encode(goals)  # raises the grammar's GoalError
        templates = self.partner.templates(goals if organise_for is None else list(organise_for))
        fixed = [] if scenes is None else [(i, scene_from_dicts(s, self.num_objects, self.vocabulary))
                                            for i, s in enumerate(scenes) if s is not None]
        self.reset_encoded(ids, rng, rows, templates, fixed)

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


RESET_OPTIONS = ("goal", "scene", "organise_for")


def check_options(options: Mapping[str, Any] | None, allowed: Sequence[str]) -> Mapping[str, Any]:
    """The reset options, after checking every key is known (a typo must not silently give a random scene)."""
    options = options or {}
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"unknown reset options {unknown}: options are {', '.join(allowed)}")
    return options


class PlaygroundEnv(gym.Env[np.ndarray, np.ndarray]):
    """The IMAGINE Playground (SPEC §2): an agent in [−1.2, 1.2]² with a gripper and 3 objects.

    ## Description
    One arena of :class:`Playground`. ``backend="kinematic"`` is the original's dynamics; ``"physics"`` the pymunk
    one (``physics=PhysicsConfig(...)``). ``env.unwrapped.playground`` exposes the scene (``scene``: types, colors,
    RGB, initial sizes and positions), the backend arrays (``backend``), the active goal and ``outcome()``.

    ## Observation
    240 float32 values ``[o_t, o_t − o_0]`` (SPEC §2.4, see ``observation.py``); slot 0 is the goal object.

    ## Action
    ``Box(-1, 1, (3,))``: displacement ``0.15·a[0:2]``, gripper closed iff ``a[2] > 0``. Values are clipped;
    NaN/inf raise ``ValueError``.

    ## Rewards
    1.0 when the active goal is satisfied by the current state per the description rules, else 0.0 (always 0.0
    without a goal).

    ## Episode end
    Never terminated; truncated after ``episode_steps`` steps (default 50; the registered ``TimeLimit`` of 50 is a
    safety net: to change the length pass both, ``gym.make(id, episode_steps=T, max_episode_steps=T)``, since the
    env cannot see its wrappers). On that step ``info["descriptions"] = {"train": [...], "test": [...],
    "extra": [...]}`` (sorted lists).

    ## Reset options
    ``{"goal": "Grasp red cat"}`` organises the scene for that goal and makes it active (invalid goals raise
    ``grammar.goals.GoalError``); ``{"organise_for": "Grasp red blue thing"}`` organises for any words (imagined
    goals) without an active goal unless ``goal`` is also given; ``{"scene": [{"type", "rgb", "size", "position"},
    ...]}`` sets the objects exactly (3 of them; the color name comes from the RGB; errors name the bad field).
    No option: a random scene and no goal. ``info`` holds ``"goal"``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        backend: str = "kinematic",
        physics: Any = None,
        *,
        episode_steps: int = EPISODE_STEPS,
        scene_config: SceneConfig | None = None,
        shuffle_slots: bool = False,
        vocabulary: Vocabulary = DEFAULT_VOCABULARY,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (use the recorder layer)")
        self.playground = Playground(
            1, backend=backend, physics=physics, scene_config=scene_config, shuffle_slots=shuffle_slots,
            vocabulary=vocabulary,
        )
        size = self.playground.observation_size
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(size,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.render_mode = render_mode
        self.episode_steps = episode_steps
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
        super().reset(seed=seed)
        opts = check_options(options, RESET_OPTIONS)
        goal = opts.get("goal")
        organise = [opts["organise_for"]] if opts.get("organise_for") is not None else None
        scenes = [opts["scene"]] if opts.get("scene") is not None else None
        self.playground.reset_arenas(self._ids, self.np_random, [goal], organise, scenes)
        self._t, self._needs_reset = 0, False
        return self.playground.observation()[0], {"goal": goal}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3,):
            raise ValueError(f"action must have shape (3,), got {a.shape}")
        done = self.playground.step(a[None])
        obs = self.playground.observation()[0]
        self._t += 1
        truncated = self._t >= self.episode_steps
        info = {"descriptions": self.playground.describe(self._ids)[0]} if truncated else {}
        return obs, 1.0 if done[0] else 0.0, False, truncated, info
