"""A pymunk debug-draw back-end that captures what a Space holds as Rerun primitives (circles, outlines, joints).

:class:`RerunDebugDraw` is a :class:`pymunk.SpaceDebugDrawOptions`: ``space.debug_draw(options)`` (Chipmunk's own
traversal, :meth:`RerunDebugDraw.capture`) fills a :class:`DrawFrame` through the ``draw_*`` hooks. Constraints
are drawn by this module rather than by Chipmunk, so that a frame tells the grasp joint (between two dynamic bodies)
from the agent's drive (to its kinematic control body): each anchored constraint becomes a strip
body A → anchor A → anchor B → body B. Joints without anchors (``GearJoint``, motors, rotary limits) are not drawn.

For a Space holding many arenas, Chipmunk's traversal visits every arena; :meth:`RerunDebugDraw.capture_shapes`
draws only the shapes it is given (pick them once with :func:`shapes_in_region`), translated to arena coordinates,
at a cost independent of the number of shapes elsewhere (constraints are still found through the Space's list).
Static shapes are skipped per frame; capture them once with ``include_static=True`` and log them as static data.

Frames hold plain tuples; :func:`send_frames` turns a list of frames into a few uniform numpy arrays (2-point
segments, 4-point joint strips), which Rerun converts without a per-strip Python loop.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pymunk
import rerun as rr

from imagine_phys.viz import palette as pal

#: Half-length of the tick drawn at a contact point (arena units; Chipmunk's own ticks are 4 pixels: huge here).
COLLISION_TICK = 0.03
_CIRCLE, _SEGMENT, _POLY = 0, 1, 2
_ANCHORED = (pymunk.PivotJoint, pymunk.PinJoint, pymunk.SlideJoint, pymunk.DampedSpring)
Color = tuple[int, int, int, int]
Pose = tuple[float, float, float, float]  # x, y, cos θ, sin θ


@dataclass
class DrawFrame:
    """Primitives of one debug draw, in the drawer's coordinates (the arena frame)."""

    circles: list[tuple[float, float, float]] = field(default_factory=list)  # x, y, radius
    circle_colors: list[Color] = field(default_factory=list)
    segments: list[tuple[float, float, float, float]] = field(default_factory=list)  # segment shapes, rotation ticks
    segment_colors: list[Color] = field(default_factory=list)
    polygons: list[np.ndarray] = field(default_factory=list)  # closed (n + 1, 2) strips
    polygon_colors: list[Color] = field(default_factory=list)
    joints: list[tuple[float, ...]] = field(default_factory=list)  # 4 points (8 floats): dynamic–dynamic constraints
    drives: list[tuple[float, ...]] = field(default_factory=list)  # 4 points: constraints to a kinematic/static body
    collisions: list[tuple[float, float, float, float]] = field(default_factory=list)  # contact ticks

    @property
    def num_primitives(self) -> int:
        """How many primitives the frame holds."""
        return sum(len(x) for x in (self.circles, self.segments, self.polygons, self.joints, self.drives,
                                    self.collisions))


def _rgba(color: Sequence[float]) -> Color:
    return (round(color[0]), round(color[1]), round(color[2]), round(color[3]))


def is_static(shape: pymunk.Shape) -> bool:
    """Whether a shape belongs to a static body."""
    return shape.body is None or shape.body.body_type == pymunk.Body.STATIC


def shapes_in_region(space: pymunk.Space, bb: pymunk.BB, *, static: bool | None = False) -> list[pymunk.Shape]:
    """Shapes of ``space`` whose bounding box overlaps ``bb``, in insertion order: non-static ones (``static=False``),
    static ones (``True``) or all (``None``)."""
    return [s for s in space.shapes if s.bb.intersects(bb) and (static is None or is_static(s) == static)]


def arena_bb(origin: Sequence[float], half_width: float) -> pymunk.BB:
    """The square of half-width ``half_width`` around ``origin``."""
    x, y = float(origin[0]), float(origin[1])
    return pymunk.BB(x - half_width, y - half_width, x + half_width, y + half_width)


def _pose(body: pymunk.Body) -> Pose:
    """(x, y, cos θ, sin θ) of a body."""
    x, y = body.position
    angle = body.angle
    return (x, y, math.cos(angle), math.sin(angle))


class RerunDebugDraw(pymunk.SpaceDebugDrawOptions):
    """Debug-draw options that collect primitives into a :class:`DrawFrame` instead of painting.

    Args:
        origin: world position of the arena origin; primitives are translated by ``-origin``.
        include_static: also draw shapes of static bodies (walls) — for a one-off static capture.
        collision_points: draw contact points as short ticks along the contact normal.
    """

    def __init__(
        self, origin: Sequence[float] = (0.0, 0.0), *, include_static: bool = False, collision_points: bool = False
    ) -> None:
        super().__init__()
        self.origin = (float(origin[0]), float(origin[1]))
        self.include_static = include_static
        self.collision_points = collision_points
        self.transform = pymunk.Transform.translation(-self.origin[0], -self.origin[1])
        flags = pymunk.SpaceDebugDrawOptions.DRAW_SHAPES
        if collision_points:
            flags |= pymunk.SpaceDebugDrawOptions.DRAW_COLLISION_POINTS
        self.flags = flags
        self._frame = DrawFrame()
        self._skip_shape = False
        self._plan: list[tuple[pymunk.Body, list[tuple]]] = []
        self._plan_shapes: Sequence[pymunk.Shape] | None = None
        self._plan_bodies: frozenset[int] = frozenset()

    # ------------------------------------------------------------------------------------------------ capture
    def capture(self, space: pymunk.Space) -> DrawFrame:
        """Draw the whole Space through Chipmunk's traversal (shapes, contact points); constraints by this module."""
        self._frame = DrawFrame()
        space.debug_draw(self)
        self._draw_constraints(space.constraints)
        return self._frame

    def capture_shapes(self, shapes: Sequence[pymunk.Shape]) -> DrawFrame:
        """Draw only ``shapes`` and the constraints of the Space that touch their bodies (geometry computed here;
        translation only). The plan (bodies, kinds, fixed offsets, colors) is cached for the last list object
        passed, so pass the same list every step (e.g. from :func:`shapes_in_region`) and a new list when the shapes
        change."""
        if shapes is not self._plan_shapes:
            self._plan = self._make_plan(shapes)
            self._plan_shapes = shapes
            self._plan_bodies = frozenset(id(body) for body, _ in self._plan)
        self._frame = frame = DrawFrame()
        ox, oy = self.origin
        poses: dict[int, Pose] = {}  # body id → (x, y, cos, sin), read once per frame
        for body, items in self._plan:
            px, py = body.position
            angle = body.angle
            cos, sin = math.cos(angle), math.sin(angle)
            poses[id(body)] = (px, py, cos, sin)
            for kind, shape, geom, color in items:
                if kind == _CIRCLE:
                    lx, ly = geom
                    x, y = px + cos * lx - sin * ly - ox, py + sin * lx + cos * ly - oy
                    r = shape.radius
                    frame.circles.append((x, y, r))
                    frame.circle_colors.append(color)
                    frame.segments.append((x, y, x + r * cos, y + r * sin))
                    frame.segment_colors.append(color)
                elif kind == _SEGMENT:
                    (ax, ay), (bx, by) = geom
                    frame.segments.append((px + cos * ax - sin * ay - ox, py + sin * ax + cos * ay - oy,
                                           px + cos * bx - sin * by - ox, py + sin * bx + cos * by - oy))
                    frame.segment_colors.append(color)
                else:
                    verts = shape.get_vertices()
                    pts = np.array([[px + cos * vx - sin * vy - ox, py + sin * vx + cos * vy - oy]
                                    for vx, vy in [*verts, verts[0]]], dtype=np.float32)
                    frame.polygons.append(pts)
                    frame.polygon_colors.append(color)
        if self._plan:
            space = self._plan[0][0].space
            if space is not None:
                ids = self._plan_bodies
                self._draw_constraints((c for c in space.constraints if id(c.a) in ids or id(c.b) in ids), poses)
        if self.collision_points:
            self._draw_arbiters(body for body, _ in self._plan)
        return frame

    def _make_plan(self, shapes: Sequence[pymunk.Shape]) -> list[tuple[pymunk.Body, list[tuple]]]:
        """Group drawable shapes by body with their kind, fixed local geometry and color."""
        by_body: dict[int, tuple[pymunk.Body, list[tuple]]] = {}
        for shape in shapes:
            if is_static(shape) and not self.include_static:
                continue
            color = _rgba(super().color_for_shape(shape))
            if isinstance(shape, pymunk.Circle):
                item = (_CIRCLE, shape, tuple(shape.offset), color)
            elif isinstance(shape, pymunk.Segment):
                item = (_SEGMENT, shape, (tuple(shape.a), tuple(shape.b)), color)
            elif isinstance(shape, pymunk.Poly):
                item = (_POLY, shape, None, color)
            else:
                continue
            by_body.setdefault(id(shape.body), (shape.body, []))[1].append(item)
        return list(by_body.values())

    # ------------------------------------------------------------------------------------------------ pymunk hooks
    def color_for_shape(self, shape: pymunk.Shape) -> pymunk.SpaceDebugColor:
        """Chipmunk asks this before drawing each shape: remember whether to skip it (static)."""
        self._skip_shape = is_static(shape) and not self.include_static
        return super().color_for_shape(shape)

    def draw_circle(
        self, pos: pymunk.Vec2d, angle: float, radius: float, outline_color: pymunk.SpaceDebugColor,
        fill_color: pymunk.SpaceDebugColor,
    ) -> None:
        """A circle shape: a ring plus a tick showing its rotation."""
        if self._skip_shape:
            return
        frame, color = self._frame, _rgba(fill_color)
        x, y = pos[0], pos[1]
        frame.circles.append((x, y, radius))
        frame.circle_colors.append(color)
        frame.segments.append((x, y, x + radius * math.cos(angle), y + radius * math.sin(angle)))
        frame.segment_colors.append(color)

    def draw_segment(self, a: pymunk.Vec2d, b: pymunk.Vec2d, color: pymunk.SpaceDebugColor) -> None:
        """A thin segment: Chipmunk uses it for contact points (segment shapes come as fat segments)."""
        if _rgba(color) == _rgba(self.collision_point_color):
            self._add_collision((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, b[0] - a[0], b[1] - a[1])
        elif not self._skip_shape:
            self._frame.segments.append((a[0], a[1], b[0], b[1]))
            self._frame.segment_colors.append(_rgba(color))

    def draw_fat_segment(
        self, a: pymunk.Vec2d, b: pymunk.Vec2d, radius: float, outline_color: pymunk.SpaceDebugColor,
        fill_color: pymunk.SpaceDebugColor,
    ) -> None:
        """A segment shape (its centre line)."""
        if not self._skip_shape:
            self._frame.segments.append((a[0], a[1], b[0], b[1]))
            self._frame.segment_colors.append(_rgba(fill_color))

    def draw_polygon(
        self, verts: Sequence[pymunk.Vec2d], radius: float, outline_color: pymunk.SpaceDebugColor,
        fill_color: pymunk.SpaceDebugColor,
    ) -> None:
        """A polygon shape, as a closed strip."""
        if not self._skip_shape:
            self._frame.polygons.append(np.array([[v[0], v[1]] for v in [*verts, verts[0]]], dtype=np.float32))
            self._frame.polygon_colors.append(_rgba(fill_color))

    def draw_dot(self, size: float, pos: pymunk.Vec2d, color: pymunk.SpaceDebugColor) -> None:
        """Chipmunk draws dots only for constraints, which this drawer draws itself."""

    # ------------------------------------------------------------------------------------------------ helpers
    def _add_collision(self, x: float, y: float, nx: float, ny: float) -> None:
        """A contact point as a short tick along the normal."""
        norm = math.hypot(nx, ny)
        if norm == 0.0:
            nx, ny, norm = 1.0, 0.0, 1.0
        dx, dy = COLLISION_TICK * nx / norm, COLLISION_TICK * ny / norm
        self._frame.collisions.append((x - dx, y - dy, x + dx, y + dy))

    def _draw_arbiters(self, bodies: Iterable[pymunk.Body]) -> None:
        """Contact points of the bodies' current arbiters, each pair of shapes once."""
        seen: set[frozenset[int]] = set()
        ox, oy = self.origin

        def visit(arbiter: pymunk.Arbiter) -> None:
            key = frozenset(id(s) for s in arbiter.shapes)
            if key in seen:
                return
            seen.add(key)
            points = arbiter.contact_point_set
            for point in points.points:
                mid = (point.point_a + point.point_b) / 2
                self._add_collision(mid[0] - ox, mid[1] - oy, points.normal[0], points.normal[1])

        for body in bodies:
            body.each_arbiter(visit)

    def _draw_constraints(
        self, constraints: Iterable[pymunk.Constraint], poses: dict[int, Pose] | None = None
    ) -> None:
        """Anchored constraints as strips A → anchor A → anchor B → B; grasp joints apart from drives. ``poses``
        holds body poses already read this frame (others are read here)."""
        ox, oy = self.origin
        poses = {} if poses is None else poses
        for c in constraints:
            if not isinstance(c, _ANCHORED):
                continue
            a, b = c.a, c.b
            xa, ya, ca, sa = poses.get(id(a)) or _pose(a)
            xb, yb, cb, sb = poses.get(id(b)) or _pose(b)
            (lax, lay), (lbx, lby) = c.anchor_a, c.anchor_b
            strip = (xa - ox, ya - oy, xa + ca * lax - sa * lay - ox, ya + sa * lax + ca * lay - oy,
                     xb + cb * lbx - sb * lby - ox, yb + sb * lbx + cb * lby - oy, xb - ox, yb - oy)
            dynamic = a.body_type == pymunk.Body.DYNAMIC and b.body_type == pymunk.Body.DYNAMIC
            (self._frame.joints if dynamic else self._frame.drives).append(strip)


# ---------------------------------------------------------------------------------------------------- sending
def _uniform_strips(
    frames: Sequence[DrawFrame], attr: str, points: int
) -> tuple[np.ndarray, np.ndarray]:
    """All frames' ``attr`` tuples as one (S, points, 2) float32 array, and the count per frame."""
    flat = [s for f in frames for s in getattr(f, attr)]
    counts = np.array([len(getattr(f, attr)) for f in frames], dtype=np.int64)
    return np.asarray(flat, dtype=np.float32).reshape(len(flat), points, 2), counts


def _send_strips(
    recording: rr.RecordingStream, entity: str, indexes: list[rr.TimeColumn], strips: np.ndarray | list,
    counts: np.ndarray, colors: np.ndarray | None = None,
) -> None:
    """Strips per row; colors per strip when given (else the entity's static style applies)."""
    n = len(strips)
    cols = rr.LineStrips2D.columns(strips=strips if n else np.zeros((0, 2, 2), dtype=np.float32), colors=colors)
    recording.send_columns(entity, indexes=indexes, columns=cols.partition(counts))


def log_frame_style(recording: rr.RecordingStream, root: str) -> None:
    """Static line widths, draw orders and the joint colors of the debug-draw entities (sent once)."""
    style = {"circles": None, "segments": None, "polygons": None, "joints": pal.PHYSICS_JOINT,
             "drives": pal.PHYSICS_DRIVE, "collisions": pal.PHYSICS_COLLISION}
    for name, color in style.items():
        radius = pal.MEDIUM if name == "joints" else pal.THIN
        colors = None if color is None else [color]
        if name == "circles":
            archetype = rr.Ellipses2D.from_fields(line_radii=[radius], draw_order=pal.ORDER_PHYSICS)
        else:
            archetype = rr.LineStrips2D.from_fields(radii=[radius], colors=colors, draw_order=pal.ORDER_PHYSICS + 1)
        recording.log(f"{root}/{name}", archetype, static=True)


def send_frames(
    recording: rr.RecordingStream, root: str, indexes: list[rr.TimeColumn], frames: Sequence[DrawFrame]
) -> None:
    """One row per frame on ``root/circles``, ``root/segments``, ``root/joints``, ``root/drives`` (and
    ``root/polygons``, ``root/collisions`` when some frame has them), columns partitioned by frame."""
    xyr = np.asarray([c for f in frames for c in f.circles], dtype=np.float32).reshape(-1, 3)
    counts = np.array([len(f.circles) for f in frames], dtype=np.int64)
    colors = np.asarray([c for f in frames for c in f.circle_colors], dtype=np.uint8).reshape(-1, 4)
    recording.send_columns(
        f"{root}/circles",
        indexes=indexes,
        columns=rr.Ellipses2D.columns(
            centers=xyr[:, :2], half_sizes=np.repeat(xyr[:, 2:], 2, axis=1), colors=colors
        ).partition(counts),
    )
    segments, counts = _uniform_strips(frames, "segments", 2)
    colors = np.asarray([c for f in frames for c in f.segment_colors], dtype=np.uint8).reshape(-1, 4)
    _send_strips(recording, f"{root}/segments", indexes, segments, counts, colors)
    for attr in ("joints", "drives"):
        strips, counts = _uniform_strips(frames, attr, 4)
        _send_strips(recording, f"{root}/{attr}", indexes, strips, counts)
    if any(f.collisions for f in frames):
        strips, counts = _uniform_strips(frames, "collisions", 2)
        _send_strips(recording, f"{root}/collisions", indexes, strips, counts)
    if any(f.polygons for f in frames):
        polygons = [p for f in frames for p in f.polygons]
        counts = np.array([len(f.polygons) for f in frames], dtype=np.int64)
        colors = np.asarray([c for f in frames for c in f.polygon_colors], dtype=np.uint8).reshape(-1, 4)
        _send_strips(recording, f"{root}/polygons", indexes, polygons, counts, colors)


def log_static_frame(recording: rr.RecordingStream, root: str, frame: DrawFrame) -> None:
    """Log a capture of the static shapes (walls) once, as static data at ``root/static``."""
    strips = [np.asarray(s, dtype=np.float32).reshape(2, 2) for s in frame.segments] + list(frame.polygons)
    if strips:
        recording.log(
            f"{root}/static",
            rr.LineStrips2D(strips, colors=frame.segment_colors + frame.polygon_colors, radii=pal.THIN,
                            draw_order=pal.ORDER_PHYSICS),
            static=True,
        )
