"""Episode recording: episodes buffered as numpy blocks, sent to Rerun as columns (a few calls per entity per flush).

Entity layout (``root`` is ``world`` by default; positions in arena coordinates, y up):

========================== ============================================================== =====================
entity                     what                                                           rows
========================== ============================================================== =====================
``world/walls``            the arena's walls, a closed strip at ±1.2                       static
``world/agent``            Points2D: agent centre, true radius; light while the gripper    one per state
                           is open, orange while it is closed
``world/objects``          Points2D: K circles of true diameter; RGB and labels (red cat)  one per state;
                                                                                           labels one per episode
``world/grasp``            LineStrips2D agent → held object (no strip when nothing held)   one per state
``world/contacts``         LineStrips2D between touching object pairs involving a supply   one per state
``world/labels``           the object labels drawn under each object                       one per state;
                                                                                           texts one per episode
``world/goal``             the goal as a label above the arena                             one per episode
``world/physics/*``        what the pymunk Space holds (physics backend, see debug_draw)   one per state
``episode/goal``           TextDocument: the goal                                          one per episode
``episode/descriptions``   TextDocument: placeholder at the start, descriptions at the end two per episode
``episode/contacts``       TextLog: onsets of supply contacts (events)                     one per event
``reward/oracle``          Scalars: the env's reward                                       steps t ≥ 1
``reward/learned/objects`` Scalars: learned per-object scores r_i (K series)               steps given
``reward/learned/or``      Scalars: the OR output                                          steps given
========================== ============================================================== =====================

A *state* is the reset state or the state after an env step: an episode of T steps has T + 1 rows. Timelines:
``step`` (states since the recording started), ``sim_time`` (simulated seconds, same rows), ``episode`` (episode
index) and any extra sequence timelines named at construction (e.g. ``epoch``). Episodes follow each other on these
timelines, so the viewer plays them like a video.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr

from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.envs.backend import contact_matrix
from imagine_phys.scene.arena import AGENT_SIZE, ARENA_HALF_WIDTH
from imagine_phys.viz import palette as pal
from imagine_phys.viz.columns import ColumnArchetype, changed_rows, plot_rows, select_rows, strips_array, text_array
from imagine_phys.viz.debug_draw import DrawFrame
from imagine_phys.viz.episode import EpisodeMeta, EpisodeTrace, StateTrace
from imagine_phys.viz.physics_columns import FrameColumns, log_frame_style, send_frame_columns
from imagine_phys.viz.sources import decode_all, trace_from_states
from imagine_phys.viz.space_trace import PhysicsRows, physics_columns

#: Buffered states above which :meth:`EpisodeRecorder.end` sends: a send costs ~7 ms whatever its size (two dozen
#: ``send_columns`` calls), ~0.02 ms per episode at this size; the buffer holds ~200 bytes per state (~13 MB).
FLUSH_STEPS = 65536
#: Seconds after which :meth:`EpisodeRecorder.end` sends anyway (a crashed or killed process loses at most this).
FLUSH_SECONDS = 10.0
#: Gap between an object's edge and its label below it (arena units).
LABEL_GAP = 0.07
#: The agent's color by gripper state (0 open, 1 closed): one entity row per step draws both.
_AGENT_COLOR = np.array([pal.AGENT, pal.GRIPPER_CLOSED], dtype=np.uint8)


def describe_markdown(descriptions: Any, episode: int) -> str:
    """Markdown for the social partner's descriptions (a ``Descriptions`` or a dict of lists)."""
    lists = descriptions.as_lists() if hasattr(descriptions, "as_lists") else dict(descriptions)
    lines = [f"### Descriptions, episode {episode}"]
    for key in ("train", "test", "extra"):
        said = sorted(lists.get(key, ()))
        lines.append(f"**{key}** ({len(said)}): " + (", ".join(said) if said else "—"))
    return "\n\n".join(lines)


def _concat_optional(traces: Sequence[EpisodeTrace | StateTrace], name: str, fill: Any, shape: tuple[int, ...]) -> Any:
    """Concatenate an optional trace field; rows of traces lacking it get ``fill``; None if no trace has it."""
    if all(getattr(t, name) is None for t in traces):
        return None
    parts = []
    for t in traces:
        value = getattr(t, name)
        parts.append(np.full((len(t), *shape), fill) if value is None else np.asarray(value).reshape(len(t), *shape))
    return np.concatenate(parts)


def concat_traces(parts: Sequence[EpisodeTrace | StateTrace]) -> EpisodeTrace | StateTrace:
    """One trace from consecutive parts of an episode."""
    if len(parts) == 1:
        return parts[0]
    traces = decode_all(list(parts))
    k = traces[0].num_objects
    return dataclasses.replace(
        concat_states(traces),
        rewards=_concat_optional(traces, "rewards", np.nan, ()),
        contacts=_concat_optional(traces, "contacts", False, (k, k)),
        object_rewards=_concat_optional(traces, "object_rewards", np.nan, (k,)),
        or_output=_concat_optional(traces, "or_output", np.nan, ()),
        physics=_concat_physics(traces),
    )


def _concat_physics(traces: Sequence[EpisodeTrace | StateTrace]) -> PhysicsRows | None:
    """The physics rows of consecutive traces (rows of traces without any draw nothing)."""
    if all(t.physics is None for t in traces):
        return None
    if all(isinstance(t.physics, list) for t in traces):
        return [part for t in traces for part in t.physics]  # type: ignore[union-attr]
    return FrameColumns.concat([
        FrameColumns.empty(len(t)) if t.physics is None else physics_columns([t.physics]) for t in traces
    ])


def concat_states(traces: Sequence[EpisodeTrace]) -> EpisodeTrace:
    """The state arrays of several traces, concatenated (optional fields left out)."""
    return EpisodeTrace(
        agent_pos=np.concatenate([t.agent_pos for t in traces]),
        gripper_closed=np.concatenate([t.gripper_closed for t in traces]),
        obj_pos=np.concatenate([t.obj_pos for t in traces]),
        obj_size=np.concatenate([t.obj_size for t in traces]),
        held=np.concatenate([t.held for t in traces]),
    )


@dataclass
class _Block:
    """One finished episode waiting to be sent."""

    meta: EpisodeMeta
    episode: int
    first_step: int
    first_time: float
    trace: EpisodeTrace | StateTrace
    descriptions: Any  # a Descriptions, a dict of lists, or None (formatted when sent)


class EpisodeRecorder:
    """Buffers whole episodes and sends them to a Rerun recording as columns.

    Args:
        recording: the Rerun stream (``rr.RecordingStream``) to send to.
        root: entity path of the arena.
        num_objects: K, objects per scene.
        contact_margin: contacts of traces that give none are computed with the contact rule plus this margin
            (the physics backend's ``contact_margin``); None: no contacts for such traces.
        flush_steps: buffered states above which :meth:`end` sends; :meth:`flush` / :meth:`close` send the rest.
        flush_seconds: :meth:`end` also sends when the last send is older than this (None: never).
        timelines: names of extra sequence timelines each :class:`EpisodeMeta` gives values for.
        y_up: log a static y-flip on ``root`` so the viewer shows y up (Rerun's 2D views draw y down).
    """

    def __init__(
        self,
        recording: rr.RecordingStream,
        *,
        root: str = "world",
        num_objects: int = 3,
        agent_size: float = AGENT_SIZE,
        arena_half_width: float = ARENA_HALF_WIDTH,
        contact_margin: float | None = 0.0,
        flush_steps: int = FLUSH_STEPS,
        flush_seconds: float | None = FLUSH_SECONDS,
        timelines: Sequence[str] = (),
        vocabulary: Vocabulary = DEFAULT_VOCABULARY,
        y_up: bool = True,
    ) -> None:
        self.recording = recording
        self.root = root.strip("/")
        self.num_objects = num_objects
        self.agent_size = agent_size
        self.arena_half_width = arena_half_width
        self.contact_margin = contact_margin
        self.flush_steps = flush_steps
        self.flush_seconds = flush_seconds
        self._last_flush = time.monotonic()
        self.timelines = tuple(timelines)
        self.vocabulary = vocabulary
        self.y_up = y_up
        self.steps_recorded = 0
        self.episodes_recorded = 0
        self._sim_time = 0.0
        self._meta: EpisodeMeta | None = None
        self._parts: list[EpisodeTrace | StateTrace] = []
        self._blocks: list[_Block] = []
        self._buffered = 0
        self._static_sent = False
        self._frame_style_sent = False

    # ------------------------------------------------------------------------------------------------ episodes
    def begin(self, meta: EpisodeMeta) -> None:
        """Start an episode (ends the previous one without descriptions if it is still open)."""
        if self._meta is not None:
            self.end()
        if len(meta.types) != self.num_objects or np.shape(meta.rgb) != (self.num_objects, 3):
            raise ValueError(f"episode meta must describe {self.num_objects} objects, got {meta.types}")
        if self.timelines and not set(self.timelines) <= set(meta.times):
            missing = sorted(set(self.timelines) - set(meta.times))
            raise ValueError(f"episode meta lacks values for timelines {missing}")
        self._meta = meta
        self._parts = []

    def add_step(
        self,
        agent_pos: np.ndarray,
        gripper_closed: bool,
        obj_pos: np.ndarray,
        obj_size: np.ndarray,
        held: int,
        *,
        reward: float | None = None,
        contacts: np.ndarray | None = None,
        object_rewards: np.ndarray | None = None,
        or_output: float | None = None,
        frame: DrawFrame | None = None,
    ) -> None:
        """Buffer one state (the reset state first, then one per env step); arrays are copied. For whole episodes
        :meth:`add_trace` is cheaper.

        Args:
            agent_pos: (2,) agent centre. gripper_closed: gripper state. obj_pos: (K, 2). obj_size: (K,) diameters.
            held: slot of the held object or -1. reward: the env's reward for the step that led here.
            contacts: (K, K) bool object contacts. object_rewards: learned r_i (K,). or_output: learned OR output.
            frame: what a :class:`~imagine_phys.viz.debug_draw.RerunDebugDraw` captured from the Space (for whole
                episodes, pass a :class:`~imagine_phys.viz.space_trace.SpaceTracer`'s rows to :meth:`add_trace`).
        """
        k = self.num_objects
        self.add_trace(
            EpisodeTrace(
                agent_pos=np.array(agent_pos, dtype=np.float32).reshape(1, 2),
                gripper_closed=np.array([bool(gripper_closed)]),
                obj_pos=np.array(obj_pos, dtype=np.float32).reshape(1, k, 2),
                obj_size=np.array(obj_size, dtype=np.float32).reshape(1, k),
                held=np.array([int(held)]),
                rewards=np.array([np.nan if reward is None else reward], dtype=np.float64),
                contacts=None if contacts is None else np.array(contacts, dtype=bool).reshape(1, k, k),
                object_rewards=None if object_rewards is None else np.array(object_rewards, dtype=np.float64)[None],
                or_output=None if or_output is None else np.array([or_output], dtype=np.float64),
                physics=None if frame is None else FrameColumns.from_frames([frame]),
            )
        )

    def add_trace(self, trace: EpisodeTrace | StateTrace) -> None:
        """Buffer consecutive states of the open episode (kept by reference: do not modify the arrays after). An
        :class:`StateTrace` is decoded when sent, with every other buffered one: the cheapest way in."""
        if self._meta is None:
            raise RuntimeError("add_trace before begin")
        if trace.num_objects != self.num_objects:
            raise ValueError(f"trace has {trace.num_objects} objects, recorder expects {self.num_objects}")
        if len(trace):
            self._parts.append(trace)

    def add_episode(self, meta: EpisodeMeta, trace: EpisodeTrace | StateTrace, descriptions: Any = None) -> None:
        """A whole episode at once: :meth:`begin`, :meth:`add_trace`, :meth:`end` (what a wrapper does per episode)."""
        if self._meta is not None:
            self.end()
        self.begin(meta)
        if trace.num_objects != self.num_objects:
            raise ValueError(f"trace has {trace.num_objects} objects, recorder expects {self.num_objects}")
        self._parts = [trace] if len(trace) else []
        self.end(descriptions)

    def end(self, descriptions: Any = None) -> None:
        """Close the episode; ``descriptions`` (``Descriptions`` or ``{"train": [...], ...}``) shown at its end."""
        meta = self._meta
        if meta is None:
            return
        self._meta = None
        if self._parts:
            trace = concat_traces(self._parts)
            self._blocks.append(
                _Block(meta, self.episodes_recorded, self.steps_recorded, self._sim_time, trace, descriptions)
            )
            r = len(trace)
            self.steps_recorded += r
            self._sim_time += meta.step_duration * r
            self._buffered += r
        self._parts = []
        self.episodes_recorded += 1
        if self._buffered >= self.flush_steps or (
            self.flush_seconds is not None and time.monotonic() - self._last_flush > self.flush_seconds
        ):
            self.flush()

    @property
    def in_episode(self) -> bool:
        """Whether an episode is open."""
        return self._meta is not None

    def close(self) -> None:
        """End any open episode and send everything buffered."""
        self.end()
        self.flush()

    # ------------------------------------------------------------------------------------------------ flushing
    def flush(self) -> None:
        """Send every finished episode buffered (a few ``send_columns`` calls per entity, however many episodes)."""
        blocks = self._blocks
        self._last_flush = time.monotonic()
        if not blocks:
            return
        if not self._static_sent:
            self._send_static()
        self._blocks, self._buffered = [], 0
        _Batch(self, blocks).send()

    def _send_static(self) -> None:
        rec, root = self.recording, self.root
        if self.y_up:
            rec.log(root, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        rec.log(
            f"{root}/walls",
            rr.LineStrips2D(
                [pal.square_strip(self.arena_half_width)], colors=[pal.WALL], radii=[pal.MEDIUM],
                draw_order=pal.ORDER_WALLS,
            ),
            static=True,
        )
        rec.log(f"{root}/agent", rr.Points2D.from_fields(radii=[self.agent_size / 2], draw_order=pal.ORDER_AGENT),
                static=True)
        rec.log(f"{root}/objects", rr.Points2D.from_fields(show_labels=False, draw_order=pal.ORDER_OBJECTS),
                static=True)
        rec.log(f"{root}/labels", rr.Points2D.from_fields(
            radii=[0.0], show_labels=True, draw_order=pal.ORDER_TEXT), static=True)
        for name, color, radius, order in (("grasp", pal.GRASP, pal.THICK, pal.ORDER_GRASP),
                                           ("contacts", pal.CONTACT, pal.MEDIUM, pal.ORDER_CONTACTS)):
            rec.log(f"{root}/{name}", rr.LineStrips2D.from_fields(colors=[color], radii=[radius], draw_order=order),
                    static=True)
        top = self.arena_half_width + 0.1
        rec.log(f"{root}/goal", rr.Points2D.from_fields(
            positions=[[0.0, top]], radii=[0.001], colors=[pal.GOAL_TEXT], show_labels=True, draw_order=pal.ORDER_TEXT,
        ), static=True)
        for doc in ("episode/goal", "episode/descriptions"):
            rec.log(doc, rr.TextDocument.from_fields(media_type=rr.MediaType.MARKDOWN), static=True)
        names = [f"r_{i} (slot {i})" for i in range(self.num_objects)]
        rec.log("reward/learned/objects", rr.SeriesLines(names=names), static=True)
        rec.log("reward/learned/or", rr.SeriesLines(names=["OR output"]), static=True)
        rec.log("reward/oracle", rr.SeriesLines(names=["oracle reward"]), static=True)
        self._static_sent = True


class _Batch:
    """The columns of a list of finished episodes, built with whole-array operations and sent."""

    def __init__(self, recorder: EpisodeRecorder, blocks: list[_Block]) -> None:
        self.rec, self.blocks, self.k = recorder, blocks, recorder.num_objects
        lengths = np.array([len(b.trace) for b in blocks])
        self.lengths = lengths
        self.starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])  # first row of each block
        self.n = int(lengths.sum())
        local = np.arange(self.n) - np.repeat(self.starts, lengths)  # row within its episode
        self.step = np.repeat([b.first_step for b in blocks], lengths) + local
        durations = np.repeat([b.meta.step_duration for b in blocks], lengths)
        self.sim_time = np.repeat([b.first_time for b in blocks], lengths) + durations * local
        self.episode = np.repeat([b.episode for b in blocks], lengths)
        self.extra = {
            name: np.repeat([int(b.meta.times[name]) for b in blocks], lengths) for name in recorder.timelines
        }
        raw = [b.trace for b in blocks]
        states = [t.states for t in raw if isinstance(t, StateTrace)]
        # the common case (every part a StateTrace): one pass for every buffered episode
        whole = trace_from_states(np.concatenate(states)) if len(states) == len(raw) else concat_states(decode_all(raw))
        self.agent = whole.agent_pos.astype(np.float32, copy=False)
        self.closed = whole.gripper_closed.astype(bool, copy=False)
        self.obj_pos = whole.obj_pos.astype(np.float32, copy=False)
        self.obj_size = whole.obj_size.astype(np.float32, copy=False)
        self.held = whole.held.astype(np.int64, copy=False)
        self.first = np.zeros(self.n, dtype=bool)  # each episode's first row: always sent (see send_rows)
        self.first[self.starts] = True
        objects = np.concatenate([self.obj_pos.reshape(self.n, -1), self.obj_size.reshape(self.n, -1)], axis=1)
        #: Rows where some object moved or resized (or an episode starts): all that objects, labels and contacts
        #: need, as everything else is a copy of the row before.
        self.objects_changed = changed_rows(objects, np.ones(self.n, dtype=np.int64), self.first)

    def indexes(self, rows: np.ndarray | slice = slice(None)) -> list[rr.TimeColumn]:
        cols = [
            rr.TimeColumn("step", sequence=self.step[rows]),
            rr.TimeColumn("sim_time", duration=self.sim_time[rows]),
            rr.TimeColumn("episode", sequence=self.episode[rows]),
        ]
        return cols + [rr.TimeColumn(name, sequence=values[rows]) for name, values in self.extra.items()]

    def send(self) -> None:
        self.send_states()
        self.send_episode_rows()
        self.send_contacts()
        self.send_scalars()
        self.send_physics()

    def send_rows(
        self, entity: str, archetype: ColumnArchetype, counts: np.ndarray, keep: np.ndarray | None = None,
        **components: np.ndarray,
    ) -> None:
        """The rows of ``entity`` where any of ``components`` (flat instances, ``counts`` per row) changed, and each
        episode's first row (see :mod:`imagine_phys.viz.columns`); or the rows ``keep`` when given."""
        if keep is None:
            keep = self.first.copy()
            for flat in components.values():
                keep |= changed_rows(flat, counts)
        selected: dict[str, Any] = {name: select_rows(flat, counts, keep)[0] for name, flat in components.items()}
        if "strips" in selected:
            selected["strips"] = strips_array(selected["strips"])
        cols = archetype.columns(**selected).partition(np.asarray(counts, dtype=np.int64)[keep])
        self.rec.recording.send_columns(entity, indexes=self.indexes(np.flatnonzero(keep)), columns=cols)

    def send_states(self) -> None:
        root, n, k = self.rec.root, self.n, self.k
        one = np.ones(n, dtype=np.int64)
        colors = _AGENT_COLOR[self.closed.astype(np.intp)]  # the gripper state, on the agent itself
        self.send_rows(f"{root}/agent", rr.Points2D, one, positions=self.agent, colors=colors)
        per_row = np.full(n, k, dtype=np.int64)
        positions, radii = self.obj_pos.reshape(-1, 2), self.obj_size.reshape(-1) / 2
        keep = self.objects_changed
        self.send_rows(f"{root}/objects", rr.Points2D, per_row, keep, positions=positions, radii=radii)
        below = self.obj_pos.copy()
        below[:, :, 1] -= self.obj_size / 2 + LABEL_GAP
        self.send_rows(f"{root}/labels", rr.Points2D, per_row, keep, positions=below.reshape(-1, 2))
        holding = self.held >= 0
        rows = np.flatnonzero(holding)
        grasp = np.stack([self.agent[rows], self.obj_pos[rows, self.held[rows]]], axis=1)
        self.send_segments(f"{root}/grasp", grasp, holding.astype(np.int64))

    def send_segments(self, entity: str, segments: np.ndarray, counts: np.ndarray) -> None:
        """Per-row sets of 2-point strips (possibly none on a row); their style is static (see ``_send_static``)."""
        strips = segments.astype(np.float32, copy=False).reshape(len(segments), 2, 2)
        self.send_rows(entity, rr.LineStrips2D, counts, strips=strips)

    def send_episode_rows(self) -> None:
        """Labels, colors, the goal and a description placeholder at each episode's first row; descriptions last."""
        rec, root, k = self.rec.recording, self.rec.root, self.k
        metas = [b.meta for b in self.blocks]
        m = len(metas)
        idx = self.indexes(self.starts)
        labels = text_array([label for meta in metas for label in meta.labels])
        rgb = np.concatenate([meta.rgb for meta in metas]).reshape(m * k, 3)
        rec.send_columns(
            f"{root}/objects",
            indexes=idx,
            columns=rr.Points2D.columns(colors=pal.rgba_u8(rgb), labels=labels).partition(np.full(m, k)),
        )
        label_colors = pal.rgba_u8(pal.label_rgb(rgb))
        rec.send_columns(f"{root}/labels", indexes=idx,
                         columns=rr.Points2D.columns(labels=labels, colors=label_colors).partition(np.full(m, k)))
        goal_labels = text_array([meta.goal for meta in metas])
        rec.send_columns(f"{root}/goal", indexes=idx, columns=rr.Points2D.columns(labels=goal_labels))
        goals = [f"**Goal:** {b.meta.goal} (episode {b.episode})" for b in self.blocks]
        rec.send_columns("episode/goal", indexes=idx, columns=rr.TextDocument.columns(text=text_array(goals)))
        rows = list(self.starts)
        texts = [f"### Descriptions, episode {b.episode}\n\n(episode in progress)" for b in self.blocks]
        for start, length, b in zip(self.starts, self.lengths, self.blocks, strict=True):
            if b.descriptions is not None:
                rows.append(start + length - 1)
                texts.append(describe_markdown(b.descriptions, b.episode))
        order = np.argsort(rows, kind="stable")
        rec.send_columns(
            "episode/descriptions",
            indexes=self.indexes(np.asarray(rows)[order]),
            columns=rr.TextDocument.columns(text=text_array([texts[i] for i in order])),
        )

    def contact_rows(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The rows where contacts can change (ascending; each episode's first among them) and the (M, K, K)
        contacts there: given by the traces, else by the contact rule. Between those rows nothing that contacts
        depend on changes, so everything about contacts is computed on them alone."""
        k, n, margin = self.k, self.n, self.rec.contact_margin
        given = [b.trace.contacts for b in self.blocks]
        if all(c is None for c in given) and margin is None:
            return None
        mask = self.objects_changed
        full = None
        if any(c is not None for c in given):
            full = np.zeros((n, k, k), dtype=bool)
            has = np.zeros(n, dtype=bool)
            for start, length, c in zip(self.starts, self.lengths, given, strict=True):
                if c is not None:
                    full[start : start + length] = np.asarray(c, dtype=bool).reshape(length, k, k)
                    has[start : start + length] = True
            mask = mask | changed_rows(full.reshape(n, -1), np.ones(n, dtype=np.int64))
        rows = np.flatnonzero(mask)
        if margin is not None:
            contacts = contact_matrix(self.obj_pos[rows], self.obj_size[rows], margin)
        else:
            contacts = np.zeros((len(rows), k, k), dtype=bool)
        if full is not None:
            contacts[has[rows]] = full[rows][has[rows]]
        return rows, contacts

    def send_contacts(self) -> None:
        """Strips between touching supply pairs (rows where they change); onsets as ``episode/contacts`` events."""
        found = self.contact_rows()
        if found is None:
            return
        rows, contacts = found
        vocab = self.rec.vocabulary
        supply = np.array([[vocab.category_of[t] == "supply" for t in b.meta.types] for b in self.blocks])
        pairs = np.triu(supply[:, :, None] | supply[:, None, :], k=1)  # (B, K, K)
        block_of = np.repeat(np.arange(len(self.blocks)), self.lengths)[rows]
        current = contacts & pairs[block_of]
        previous = np.concatenate([np.zeros_like(current[:1]), current[:-1]])
        previous[self.first[rows]] = False
        t, i, j = np.nonzero(current)
        segments = np.stack([self.obj_pos[rows[t], i], self.obj_pos[rows[t], j]], axis=1)
        counts = np.bincount(t, minlength=len(rows))
        keep = changed_rows(segments, counts, self.first[rows])  # objects moved, but maybe not the touching ones
        segments, counts = select_rows(segments, counts, keep)
        self.rec.recording.send_columns(
            f"{self.rec.root}/contacts", indexes=self.indexes(rows[keep]),
            columns=rr.LineStrips2D.columns(strips=strips_array(segments)).partition(counts),
        )
        onsets = np.argwhere(current & ~previous)
        if len(onsets) == 0:
            return
        texts = [self.contact_text(self.blocks[block_of[r]].meta, int(a), int(b)) for r, a, b in onsets]
        self.rec.recording.send_columns(
            "episode/contacts",
            indexes=self.indexes(rows[onsets[:, 0]]),
            columns=rr.TextLog.columns(text=text_array(texts), level=["INFO"] * len(texts)),
        )

    def contact_text(self, meta: EpisodeMeta, i: int, j: int) -> str:
        """``blue water touches green cactus (feeds it)``-style text of a contact onset."""
        vocab = self.rec.vocabulary
        types, labels = meta.types, meta.labels
        supply, other = (i, j) if vocab.category_of[types[i]] == "supply" else (j, i)
        text = f"{labels[supply]} touches {labels[other]}"
        category = vocab.category_of[types[other]]
        if category in vocab.growth_supplies:
            text += " (feeds it)" if vocab.grows_with(types[other], types[supply]) else " (does not feed it)"
        elif category == "furniture":
            text += " (attempted grow)"
        return text

    def send_scalars(self) -> None:
        """Reward plots: the rows where a value changes, with the samples around each change and each episode's
        first and last (the plot and every row's latest-at value are those of a sample per step)."""
        traces = [b.trace for b in self.blocks]
        series = (("reward/oracle", _concat_optional(traces, "rewards", np.nan, ()), 1),
                  ("reward/learned/objects", _concat_optional(traces, "object_rewards", np.nan, (self.k,)), self.k),
                  ("reward/learned/or", _concat_optional(traces, "or_output", np.nan, ()), 1))
        for entity, values, width in series:
            if values is None:
                continue
            values = values.reshape(self.n, width)
            rows = np.flatnonzero(~np.isnan(values).any(axis=1))
            rows = rows[plot_rows(values[rows], self.episode[rows])]
            if len(rows):
                cols = rr.Scalars.columns(scalars=values[rows].reshape(-1))
                if width > 1:
                    cols = cols.partition(np.full(len(rows), width))
                self.rec.recording.send_columns(entity, indexes=self.indexes(rows), columns=cols)

    def send_physics(self) -> None:
        """The debug-draw layer of the rows that have one (``world/physics/*``)."""
        parts = [(start, length, b.trace.physics) for start, length, b in zip(self.starts, self.lengths, self.blocks,
                                                                                strict=True)
                 if b.trace.physics is not None]
        if not parts:
            return
        if not self.rec._frame_style_sent:
            log_frame_style(self.rec.recording, f"{self.rec.root}/physics")
            self.rec._frame_style_sent = True
        rows = np.concatenate([np.arange(start, start + length) for start, length, _ in parts])
        cols = physics_columns([physics for _, _, physics in parts])
        if len(cols) != len(rows):
            raise ValueError(f"physics layer has {len(cols)} rows for {len(rows)} states")
        first = self.first[rows]
        send_frame_columns(self.rec.recording, f"{self.rec.root}/physics", lambda r: self.indexes(rows[r]), cols,
                           first)
