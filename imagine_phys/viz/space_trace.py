"""Tracing one arena of a pymunk Space every step for a few microseconds, drawn as debug-draw primitives when sent.

A :class:`SpaceTracer` keeps, per step, what a debug draw of the arena depends on: the pose (angle, x, y) of its
bodies, the radius of its circle shapes and which constraints the Space holds. Poses come from the physics
backend's own batched read (:attr:`~imagine_phys.envs.physics_sim.PhysicsSim.body_poses`, refreshed by every step at
no extra cost) or, for any other Space, from one ``pymunk.batch`` read per capture. Everything fixed (which body each
shape hangs on, shape offsets and vertices, colors, constraint anchors) is planned once, and again when the Space is
rebuilt or its constraint set changes. :meth:`SpaceTrace.columns` turns the buffered rows into the primitives
Chipmunk's own traversal draws through :class:`~imagine_phys.viz.debug_draw.RerunDebugDraw` (tested to agree):
circles with a rotation tick, segments, polygons, joints and drives as 4-point strips, in arena coordinates.

Drawn: the non-static shapes whose bounding box meets the arena's region when the plan is made, and the anchored
constraints (pivot, pin, slide joints, damped springs) between bodies of the arena or its Space's static body.
Colors are Chipmunk's debug colors at planning time. Contact points are not traced (use ``RerunDebugDraw`` with
``collision_points=True``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pb

from imagine_phys.viz.debug_draw import ANCHORED, is_static, rgba, shapes_in_region
from imagine_phys.viz.physics_columns import FrameColumns

_POSE_FIELDS = pb.BodyFields.BODY_ID | pb.BodyFields.ANGLE | pb.BodyFields.POSITION


class BatchPoses:
    """Body poses of any Space through ``pymunk.batch``: the interface of ``PhysicsSim`` the tracer uses.

    The body set is read when this is made; make a new one after adding or removing bodies. There is no way to
    tell when the geometry changed, so ``space_revision`` changes at every read (geometry re-read every capture)."""

    def __init__(self, space: pymunk.Space) -> None:
        self.space = space
        self._buf = pb.Buffer()
        pb.get_space_bodies(space, pb.BodyFields.BODY_ID, self._buf)
        ids = np.frombuffer(self._buf.int_buf(), dtype=np.uintp)
        self._row = {int(body_id): row for row, body_id in enumerate(ids)}

    @property
    def space_revision(self) -> int:
        """A new number every time it is read."""
        self._revision = getattr(self, "_revision", 0) + 1
        return self._revision

    @property
    def body_poses(self) -> np.ndarray:
        """(B, 3) ``[angle, x, y]`` of every body, read now."""
        self._buf.clear()
        pb.get_space_bodies(self.space, pb.BodyFields.ANGLE | pb.BodyFields.POSITION, self._buf)
        return np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(len(self._row), 3)

    def body_row(self, body: pymunk.Body) -> int:
        """Row of ``body`` in :attr:`body_poses`."""
        return self._row[body.id]


@dataclass(frozen=True, eq=False)
class ShapePlan:
    """What a trace's rows share: the traced bodies and, per shape kind, the body index and local geometry."""

    origin: tuple[float, float]
    circle_body: np.ndarray  # (C,) index into the traced bodies
    circle_offset: np.ndarray  # (C, 2) local centre
    circle_colors: np.ndarray  # (C, 4) uint8
    segment_body: np.ndarray  # (S,)
    segment_ends: np.ndarray  # (S, 2, 2) local end points
    segment_colors: np.ndarray  # (S, 4)
    polygon_body: np.ndarray  # (P,)
    polygon_vertices: tuple[np.ndarray, ...]  # local (n, 2) each
    polygon_colors: np.ndarray  # (P, 4)


@dataclass(frozen=True, eq=False)
class ConstraintPlan:
    """The drawn constraints at some rows, one tuple each: body indexes a and b, the local anchors on a and on b,
    and whether both bodies are dynamic (a joint such as the grasp, rather than a drive). Plain tuples: a plan is
    made at every grasp, and numpy arrays cost more to build than the few rows that use them."""

    items: tuple[tuple[int, int, float, float, float, float, bool], ...]


@dataclass
class SpaceTrace:
    """Buffered rows of a :class:`SpaceTracer`: poses (R, B, 3) and, per row, which geometry state held (the circle
    radii and the constraints, which change only on events)."""

    plan: ShapePlan
    poses: np.ndarray
    state_rows: np.ndarray  # (R,) index into radii / constraint_plans
    radii: np.ndarray  # (G, C) circle radii of each geometry state
    constraint_plans: tuple[ConstraintPlan, ...]  # (G,)

    def __len__(self) -> int:
        return len(self.poses)

    @staticmethod
    def columns(traces: Sequence[SpaceTrace]) -> FrameColumns:
        """The primitives of every row of ``traces`` (in order), computed with whole-array operations; runs of
        traces sharing a plan are computed together."""
        parts, start = [], 0
        while start < len(traces):
            end = start + 1
            while end < len(traces) and traces[end].plan is traces[start].plan:
                end += 1
            parts.append(_columns_of_run(traces[start:end]))
            start = end
        return FrameColumns.concat(parts) if parts else FrameColumns.empty(0)


def _world(xy: np.ndarray, cos: np.ndarray, sin: np.ndarray, body: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World (arena) points of body-local points: ``body`` (K,) or (R, K) body indexes, ``local`` (K, 2) or
    (R, K, 2); returns (R, K, 2) float32."""
    if body.ndim == 1:
        c, s, out = cos[:, body], sin[:, body], xy[:, body]  # fancy indexing copies: ``out`` is ours
    else:  # one flat take per array: much faster than 2-D fancy indexing
        flat = body + (np.arange(len(xy)) * xy.shape[1])[:, None]
        c, s = np.take(cos, flat), np.take(sin, flat)
        out = np.take(xy.reshape(-1, 2), flat, axis=0)
    if np.any(local):
        lx, ly = local[..., 0].astype(np.float32), local[..., 1].astype(np.float32)
        out[..., 0] += c * lx - s * ly
        out[..., 1] += s * lx + c * ly
    return out


def _state_table(run: Sequence[SpaceTrace]) -> tuple[np.ndarray, np.ndarray, list[ConstraintPlan], np.ndarray]:
    """The geometry states of a run of traces, numbered across the run: each row's state (R,), the radii of each
    state (G, C), the distinct constraint plans (each once: most rows share the drive-only plan) and each state's
    plan (G,)."""
    states_per_trace = np.array([len(t.constraint_plans) for t in run], dtype=np.intp)
    first_state = np.concatenate([[0], np.cumsum(states_per_trace)[:-1]])
    state_rows = np.concatenate([t.state_rows for t in run]) + np.repeat(first_state, [len(t) for t in run])
    radii = np.concatenate([t.radii for t in run])
    plans: list[ConstraintPlan] = []
    slot: dict[int, int] = {}
    for plan in (p for t in run for p in t.constraint_plans):
        if id(plan) not in slot:
            slot[id(plan)] = len(plans)
            plans.append(plan)
    plan_of_state = np.array([slot[id(p)] for t in run for p in t.constraint_plans], dtype=np.intp)
    return state_rows, radii, plans, plan_of_state


def _constraint_table(plans: Sequence[ConstraintPlan], row_plan: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per row, the drawn constraints padded to the most any row has: (R, M) a, b, valid, dynamic; (R, M, 2) anchors."""
    m = max((len(p.items) for p in plans), default=0)
    table = np.zeros((len(plans), m, 8))  # a, b, anchor a (2), anchor b (2), dynamic, valid
    for i, p in enumerate(plans):
        if p.items:
            table[i, : len(p.items), :7] = p.items
            table[i, : len(p.items), 7] = 1.0
    rows = np.take(table, row_plan, axis=0)
    return (rows[..., 0].astype(np.intp), rows[..., 1].astype(np.intp), rows[..., 7] > 0, rows[..., 6] > 0,
            rows[..., 2:4], rows[..., 4:6])


def _columns_of_run(run: Sequence[SpaceTrace]) -> FrameColumns:
    """Primitives of traces sharing one plan, in float32 (what is sent)."""
    plan = run[0].plan
    poses = np.concatenate([t.poses for t in run])  # a copy: shifted in place
    if any(plan.origin):
        poses[..., 1:] -= np.asarray(plan.origin)
    state_rows, state_radii, plans, plan_of_state = _state_table(run)
    radii = state_radii[state_rows].astype(np.float32)
    n = len(poses)
    poses = poses.astype(np.float32)
    xy = np.ascontiguousarray(poses[..., 1:])
    cos, sin = np.cos(poses[..., 0]), np.sin(poses[..., 0])
    cols = FrameColumns.empty(n)

    b = plan.circle_body
    c, m = len(b), len(plan.segment_body)
    centers = _world(xy, cos, sin, b, plan.circle_offset)  # (R, C, 2)
    circles = np.empty((n, c, 3), np.float32)
    circles[..., :2], circles[..., 2] = centers, radii
    segments = np.empty((n, c + m, 2, 2), np.float32)  # the circles' rotation ticks, then segment shapes
    segments[:, :c, 0] = centers
    segments[:, :c, 1, 0] = centers[..., 0] + radii * cos[:, b]
    segments[:, :c, 1, 1] = centers[..., 1] + radii * sin[:, b]
    for end in range(2):
        segments[:, c:, end] = _world(xy, cos, sin, plan.segment_body, plan.segment_ends[:, end])
    cols.circles, cols.circle_counts = circles.reshape(n * c, 3), np.full(n, c, np.int64)
    cols.circle_colors = np.tile(plan.circle_colors, (n, 1))
    cols.segments, cols.segment_counts = segments.reshape(-1, 2, 2), np.full(n, c + m, np.int64)
    cols.segment_colors = np.tile(np.concatenate([plan.circle_colors, plan.segment_colors]), (n, 1))
    cols.style_rows = np.zeros(n, dtype=bool)  # colors are the plan's: they can change only where a run starts
    cols.style_rows[:1] = True

    if len(plan.polygon_body):
        per_polygon = []
        for body, verts in zip(plan.polygon_body, plan.polygon_vertices, strict=True):
            closed = np.concatenate([verts, verts[:1]])
            per_polygon.append(_world(xy, cos, sin, np.full(len(closed), body), closed))
        cols.polygons = [p[r] for r in range(n) for p in per_polygon]
        cols.polygon_colors = np.tile(plan.polygon_colors, (n, 1))
        cols.polygon_counts = np.full(n, len(per_polygon), np.int64)

    a, bb, valid, dynamic, anchor_a, anchor_b = _constraint_table(plans, plan_of_state[state_rows])
    if valid.shape[1]:
        zero = np.zeros(2)
        strips = np.stack([_world(xy, cos, sin, a, zero), _world(xy, cos, sin, a, anchor_a),
                           _world(xy, cos, sin, bb, anchor_b), _world(xy, cos, sin, bb, zero)], axis=2)  # (R, M, 4, 2)
        for mask, name in ((valid & dynamic, "joint"), (valid & ~dynamic, "drive")):
            setattr(cols, f"{name}s", strips[mask])
            setattr(cols, f"{name}_counts", mask.sum(axis=1).astype(np.int64))
    return cols


class SpaceTracer:
    """Captures one arena of a Space every step into numpy buffers (see the module docstring).

    Args:
        source: a ``PhysicsSim`` whose arenas are in one Space, or ``PhysicsSim.arena_space(i)`` for arena i of
            any (poses from the simulation's own read); or a ``pymunk.Space`` (read through ``pymunk.batch``).
        region: the arena's square; None: every non-static shape of the Space.
        origin: world position of the arena origin (primitives are in arena coordinates).
    """

    def __init__(
        self, source: Any, region: pymunk.BB | None = None, origin: Sequence[float] = (0.0, 0.0)
    ) -> None:
        self._source = BatchPoses(source) if isinstance(source, pymunk.Space) else source
        self.region = region
        self.origin = (float(origin[0]), float(origin[1]))
        self._trace_parts: list[SpaceTrace] = []
        self._n = 0
        self._plan_shapes()

    # ------------------------------------------------------------------------------------------------ planning
    def _plan_shapes(self) -> None:
        """Plan the shapes of the current Space and start new buffers (rows so far are kept for :meth:`take`)."""
        if self._n:
            self._flush_rows()
        space = self._source.space
        self._space: pymunk.Space = space
        shapes = [s for s in (space.shapes if self.region is None else shapes_in_region(space, self.region))
                  if not is_static(s)]
        bodies: list[pymunk.Body] = []
        index: dict[int, int] = {}

        def body_index(body: pymunk.Body | None) -> int:
            if body is None:  # is_static() let through only shapes with a body; constraints always have two
                raise ValueError("a shape without a body has no pose to trace")
            if id(body) not in index:
                index[id(body)] = len(bodies)
                bodies.append(body)
            return index[id(body)]

        options = pymunk.SpaceDebugDrawOptions()
        kinds: dict[str, list[Any]] = {"circle": [], "segment": [], "polygon": []}
        for shape in shapes:
            color = rgba(options.color_for_shape(shape))
            if isinstance(shape, pymunk.Circle):
                kinds["circle"].append((body_index(shape.body), tuple(shape.offset), color, shape))
            elif isinstance(shape, pymunk.Segment):
                kinds["segment"].append((body_index(shape.body), (tuple(shape.a), tuple(shape.b)), color))
            elif isinstance(shape, pymunk.Poly):
                verts = np.array([tuple(v) for v in shape.get_vertices()], dtype=np.float64).reshape(-1, 2)
                kinds["polygon"].append((body_index(shape.body), verts, color))
        for body in list(bodies):  # bodies joined to the arena's bodies by a constraint (the agent's control body)
            for constraint in body.constraints:
                if constraint in space.constraints:
                    body_index(constraint.a)
                    body_index(constraint.b)
        # Keep poses in the source's row order, so that one arena's bodies (contiguous rows) are a slice to copy.
        found_rows = np.array([self._source.body_row(b) for b in bodies], dtype=np.intp)
        order = np.argsort(found_rows, kind="stable")
        position = np.empty(len(order), np.intp)
        position[order] = np.arange(len(order))
        self._index = {key: int(position[i]) for key, i in index.items()}
        self._rows = found_rows[order]
        lo = int(self._rows[0]) if len(self._rows) else 0
        contiguous = bool(len(self._rows)) and (self._rows == np.arange(lo, lo + len(self._rows))).all()
        self._take: slice | np.ndarray = slice(lo, lo + len(self._rows)) if contiguous else self._rows
        self._circle_shapes = [item[3] for item in kinds["circle"]]

        def arr(items: list[Any], i: int, shape: tuple[int, ...], dtype: type) -> np.ndarray:
            values: np.ndarray = np.array([item[i] for item in items], dtype=dtype).reshape(len(items), *shape)
            return position[values] if i == 0 else values  # body indexes follow the row order

        self._plan = ShapePlan(
            origin=self.origin,
            circle_body=arr(kinds["circle"], 0, (), np.intp),
            circle_offset=arr(kinds["circle"], 1, (2,), np.float64),
            circle_colors=arr(kinds["circle"], 2, (4,), np.uint8),
            segment_body=arr(kinds["segment"], 0, (), np.intp),
            segment_ends=arr(kinds["segment"], 1, (2, 2), np.float64),
            segment_colors=arr(kinds["segment"], 2, (4,), np.uint8),
            polygon_body=arr(kinds["polygon"], 0, (), np.intp),
            polygon_vertices=tuple(item[1] for item in kinds["polygon"]),
            polygon_colors=arr(kinds["polygon"], 2, (4,), np.uint8),
        )
        self._capacity = 64
        self._poses = np.empty((self._capacity, len(bodies), 3))
        self._state_row = np.empty(self._capacity, np.intp)
        self._states: list[tuple[tuple[float, ...], ConstraintPlan]] = []
        self._constraints: tuple[pymunk.Constraint, ...] | None = None
        self._recent_plans: dict[tuple[pymunk.Constraint, ...], ConstraintPlan] = {}
        self._revision: int | None = None
        self._state = -1

    def _read_geometry(self) -> None:
        """Read the circle radii and the constraint set; start a new geometry state if either changed."""
        radii = tuple([s.radius for s in self._circle_shapes])
        constraints = tuple(self._space.constraints)
        if self._states and constraints == self._constraints and radii == self._states[-1][0]:
            return
        plan = self._recent_plans.pop(constraints, None)  # a grasp released: the constraint set of before
        if plan is None:
            plan = self._plan_constraints(constraints)
        self._recent_plans[constraints] = plan
        while len(self._recent_plans) > 4:
            del self._recent_plans[next(iter(self._recent_plans))]
        self._constraints = constraints
        self._states.append((radii, plan))
        self._state = len(self._states) - 1

    def _plan_constraints(self, constraints: tuple[pymunk.Constraint, ...]) -> ConstraintPlan:
        index = self._index
        dynamic = pymunk.Body.DYNAMIC
        items = []
        for c in constraints:
            a, b = c.a, c.b
            if isinstance(c, ANCHORED) and id(a) in index and id(b) in index:
                (ax, ay), (bx, by) = c.anchor_a, c.anchor_b
                items.append((index[id(a)], index[id(b)], ax, ay, bx, by,
                              a.body_type == dynamic and b.body_type == dynamic))
        return ConstraintPlan(tuple(items))

    # ------------------------------------------------------------------------------------------------ capture
    def capture(self) -> None:
        """Keep one row: the arena as the Space holds it now. Geometry (radii, constraints) is re-read when the
        source's ``space_revision`` changes."""
        source = self._source
        if source.space_revision != self._revision:  # a rebuilt Space has a new revision too
            self._refresh()
        n = self._n
        if n == self._capacity:
            self._grow()
        self._poses[n] = source.body_poses[self._take]
        self._state_row[n] = self._state
        self._n = n + 1

    def _refresh(self) -> None:
        """Plan afresh if the backend rebuilt its Space (a restore); re-read the geometry."""
        if self._source.space is not self._space:
            self._plan_shapes()
        self._read_geometry()
        self._revision = self._source.space_revision

    def _grow(self) -> None:
        self._capacity *= 2
        poses = np.empty((self._capacity, *self._poses.shape[1:]))
        poses[: self._n] = self._poses[: self._n]
        rows = np.empty(self._capacity, np.intp)
        rows[: self._n] = self._state_row[: self._n]
        self._poses, self._state_row = poses, rows

    def _flush_rows(self) -> None:
        """Move the rows captured so far into a :class:`SpaceTrace` part (the current geometry state stays)."""
        n = self._n
        if n:
            first = int(self._state_row[0])  # states only grow: rows use states[first:]
            states = self._states[first:]
            self._trace_parts.append(SpaceTrace(
                plan=self._plan, poses=self._poses[:n].copy(),
                state_rows=self._state_row[:n] - first,
                radii=np.array([r for r, _ in states], dtype=np.float64).reshape(len(states), len(self._circle_shapes)),
                constraint_plans=tuple(c for _, c in states),
            ))
            self._states = self._states[-1:]
            self._state = 0
        self._n = 0

    def take(self) -> list[SpaceTrace]:
        """The rows captured since the last take (one part per plan), and a fresh start."""
        self._flush_rows()
        parts, self._trace_parts = self._trace_parts, []
        return parts



#: The physics rows of (part of) an episode: traced rows or ready primitives (from Chipmunk's traversal).
PhysicsRows = FrameColumns | list[SpaceTrace]


def rows_of(item: PhysicsRows) -> int:
    """How many rows ``item`` holds."""
    return len(item) if isinstance(item, FrameColumns) else sum(len(t) for t in item)


def physics_columns(items: Sequence[PhysicsRows]) -> FrameColumns:
    """The primitives of consecutive row sets, traces computed together in runs."""
    parts: list[FrameColumns] = []
    run: list[SpaceTrace] = []
    for item in items:
        if isinstance(item, FrameColumns):
            if run:
                parts.append(SpaceTrace.columns(run))
                run = []
            parts.append(item)
        else:
            run.extend(item)
    if run:
        parts.append(SpaceTrace.columns(run))
    return FrameColumns.concat(parts) if parts else FrameColumns.empty(0)
