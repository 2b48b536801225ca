"""``RecordEpisodes``: a gymnasium wrapper recording every K-th episode of a Playground env to a Rerun file.

In the style of gymnasium's ``RecordVideo``: a trigger on the episode index decides which episodes are recorded;
nothing is sent while an episode runs. Each recorded step costs one list append (the observation the env returns
fresh every step), plus, on the physics backend, one :class:`~imagine_phys.viz.space_trace.SpaceTracer` capture
(a copy of the body poses, and the radii and constraints when they change: ~1–2 µs). At the episode's end the
observations are stacked and the learned reward (if a scorer is given) is evaluated in one batched call; decoding
the states, the contacts (the backend's contact rule) and the debug-draw geometry happen when the buffer is sent,
for all buffered episodes at once (see ``scripts/bench_recording.py`` for what it all costs).
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import rerun as rr

from imagine_phys.viz.blueprint import episode_blueprint
from imagine_phys.viz.debug_draw import DrawFrame, RerunDebugDraw, arena_bb, log_static_frame, shapes_in_region
from imagine_phys.viz.episode import EpisodeMeta, StateTrace
from imagine_phys.viz.physics_columns import FrameColumns
from imagine_phys.viz.recorder import FLUSH_STEPS, EpisodeRecorder
from imagine_phys.viz.sources import compact_states, meta_from_playground
from imagine_phys.viz.space_trace import SpaceTracer

#: ``scorer(states (R, 240), goal) -> (object_probs (R, K) or None, prob (R,))``: a learned reward to display.
Scorer = Callable[[np.ndarray, str], tuple[np.ndarray | None, np.ndarray]]
#: Margin around the arena's walls when selecting its shapes in a many-arena Space.
REGION_MARGIN = 0.5


def open_recording(
    path: str | Path, *, application_id: str = "imagine-phys", recording_id: str | None = None, blueprint: Any = None,
) -> rr.RecordingStream:
    """A recording stream saving to ``path`` (parent folders created), with a default viewer layout."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recording = rr.RecordingStream(application_id, recording_id=recording_id or str(uuid.uuid4()))
    recording.save(path, default_blueprint=blueprint if blueprint is not None else episode_blueprint())
    return recording


class PhysicsCapture:
    """The debug-draw layer of one arena of a physics backend (``origins`` and ``arena_space(arena)``: the Space
    holding the arena, with ``body_poses``; or, for a backend without it, ``space`` and ``body_poses`` themselves).

    ``mode="trace"`` keeps body poses every step (:class:`~imagine_phys.viz.space_trace.SpaceTracer`);
    ``mode="traversal"`` runs Chipmunk's debug-draw traversal every step (:class:`RerunDebugDraw`: the reference,
    ~20× the cost; the Space must hold this arena only)."""

    def __init__(self, backend: Any, arena: int = 0, mode: str = "trace") -> None:
        if mode not in ("trace", "traversal"):
            raise ValueError(f"physics drawing mode must be 'trace' or 'traversal', got {mode!r}")
        origin = backend.origins[arena]
        half = float(backend.arena_half_width) + REGION_MARGIN
        self.backend = backend
        #: Where the arena's Space and body poses are read (it follows a rebuilt Space).
        self.source = backend.arena_space(arena) if hasattr(backend, "arena_space") else backend
        self.region = arena_bb(origin, half)
        self.origin = (float(origin[0]), float(origin[1]))
        self.tracer = SpaceTracer(self.source, self.region, origin) if mode == "trace" else None
        self.drawer = RerunDebugDraw(origin) if mode == "traversal" else None
        self._frames: list[DrawFrame] = []
        #: Keep what the arena holds now (one row): the tracer's own method, called every step without a hop.
        self.capture: Callable[[], None] = self.tracer.capture if self.tracer is not None else self._traverse

    def _traverse(self) -> None:
        assert self.drawer is not None
        self._frames.append(self.drawer.capture(self.source.space))

    def take(self) -> Any:
        """The rows captured since the last take (``PhysicsRows``), and a fresh start."""
        if self.tracer is not None:
            return self.tracer.take()
        frames, self._frames = self._frames, []
        return FrameColumns.from_frames(frames)

    def static_frame(self) -> DrawFrame:
        """The arena's static shapes (walls), for a one-off static log."""
        walls = shapes_in_region(self.source.space, self.region, static=True)
        return RerunDebugDraw(self.origin, include_static=True).capture_static(walls)


def playground_of(env: gym.Env) -> Any:
    """The ``Playground`` behind one of our envs (``env.unwrapped.playground``), or a clear error."""
    playground = getattr(env.unwrapped, "playground", None)
    if playground is None:
        raise TypeError(f"{type(env.unwrapped).__name__} has no `playground`: RecordEpisodes needs a Playground env")
    return playground


class RecordEpisodes(gym.Wrapper):
    """Record episodes of a Playground env (either backend) to a Rerun ``.rrd`` file.

    Args:
        env: an env whose ``unwrapped.playground`` is a ``Playground`` (``ImaginePhys/Playground*-v0``).
        path: the ``.rrd`` file to write (ignored when ``recording`` is given).
        every: record episodes 0, K, 2K, … (``episode_trigger`` overrides it).
        episode_trigger: ``trigger(episode_index) -> bool``.
        draw_physics: on the physics backend, add the debug-draw layer (what the Space holds) every step: True or
            ``"trace"`` (body poses kept per step, drawn when sent), ``"traversal"`` (Chipmunk's debug-draw
            traversal every step: the reference, slower), False (none).
        scorer: a learned reward to show (per-object r_i and the OR output), e.g. from
            :func:`imagine_phys.viz.learned.reward_model_scorer`.
        recording: an open ``rr.RecordingStream`` to write to instead of a new file (not closed by ``close``).
    """

    def __init__(
        self,
        env: gym.Env,
        path: str | Path | None = None,
        every: int = 1,
        *,
        episode_trigger: Callable[[int], bool] | None = None,
        draw_physics: bool | str = True,
        scorer: Scorer | None = None,
        recording: rr.RecordingStream | None = None,
        flush_steps: int = FLUSH_STEPS,
    ) -> None:
        super().__init__(env)
        if every < 1:
            raise ValueError(f"every must be >= 1, got {every}")
        if recording is None and path is None:
            raise ValueError("give a path or a recording")
        self.playground = playground_of(env)
        if self.playground.num_arenas != 1:
            raise TypeError("RecordEpisodes records single envs; for a vector env pass each arena's observations to "
                            "TrainingRecorder.log_episode")
        self.episode_trigger = episode_trigger or (lambda i: i % every == 0)
        self.scorer = scorer
        self._owns_recording = recording is None
        self.recording = recording if recording is not None else open_recording(path)  # type: ignore[arg-type]
        backend = self.playground.backend
        self.recorder = EpisodeRecorder(
            self.recording, num_objects=self.playground.num_objects, contact_margin=backend.contact_margin,
            flush_steps=flush_steps,
        )
        mode = "trace" if draw_physics is True else draw_physics
        self.physics = PhysicsCapture(backend, mode=mode) if mode and hasattr(backend, "space") else None
        self._capture = self.physics.capture if self.physics is not None else None
        self._static_logged = False
        self.episode_index = -1
        self._meta: EpisodeMeta | None = None
        self._obs: list[np.ndarray] = []
        self._rewards: list[float] = []
        self._closed = False

    @property
    def recording_episode(self) -> bool:
        """Whether the current episode is being recorded."""
        return self._meta is not None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._finish(None)
        self.episode_index += 1
        if self.episode_trigger(self.episode_index):
            self._meta = meta_from_playground(self.playground, 0, goal=info.get("goal"))
            self._obs, self._rewards = [obs], [np.nan]
            if self.physics is not None:
                if not self._static_logged:
                    log_static_frame(self.recording, f"{self.recorder.root}/physics", self.physics.static_frame())
                    self._static_logged = True
                self.physics.take()  # drop rows of an episode that was not recorded
                self.physics.capture()
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        out = self.env.step(action)
        if self._meta is not None:  # the hot path of a recording: appends only
            self._obs.append(out[0])
            self._rewards.append(float(out[1]))
            if self._capture is not None:
                self._capture()
            if out[2] or out[3]:
                self._finish(out[4].get("descriptions"))
        return out

    def _finish(self, descriptions: Any) -> None:
        """Turn the buffered observations into a trace and hand the episode to the recorder."""
        meta = self._meta
        if meta is None:
            return
        self._meta = None
        observations = np.concatenate(self._obs).reshape(len(self._obs), -1)  # 3× faster than np.stack here
        trace = StateTrace(
            compact_states(observations, self.playground.num_objects, len(self.playground.vocabulary.types_sorted)),
            rewards=np.array(self._rewards), physics=None if self.physics is None else self.physics.take(),
        )
        if self.scorer is not None and meta.goal != "(no goal)":
            object_probs, prob = self.scorer(observations, meta.goal)
            trace.object_rewards = None if object_probs is None else np.asarray(object_probs)
            trace.or_output = np.asarray(prob)
        self.recorder.add_episode(meta, trace, descriptions)
        self._obs, self._rewards = [], []

    def close(self) -> None:
        """Record the open episode (without descriptions), send everything, close the file we opened."""
        if not self._closed:
            self._closed = True
            self._finish(None)
            self.recorder.close()
            self.recording.flush()
            if self._owns_recording:
                self.recording.disconnect()
        super().close()
