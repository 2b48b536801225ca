"""A pymunk debug-draw back-end that captures what a Space holds as Rerun primitives (circles, outlines, joints).

:class:`RerunDebugDraw` is a :class:`pymunk.SpaceDebugDrawOptions`: ``space.debug_draw(options)`` (Chipmunk's own
traversal, :meth:`RerunDebugDraw.capture`) fills a :class:`DrawFrame` through the ``draw_*`` hooks. Constraints
are drawn by this module rather than by Chipmunk, so that a frame tells the grasp joint (between two dynamic bodies)
from the agent's drive (to its kinematic control body): each anchored constraint becomes a strip
body A → anchor A → anchor B → body B. Joints without anchors (``GearJoint``, motors, rotary limits) are not drawn.

This traversal is the reference for what a recording shows, and draws the static walls once
(:func:`log_static_frame`). Per step, recordings use :class:`~imagine_phys.viz.space_trace.SpaceTracer`, which
keeps only body poses and draws the same primitives from them at send time (~20× cheaper); pass
``draw_physics="traversal"`` to :class:`~imagine_phys.viz.wrappers.RecordEpisodes` to run this traversal every step
instead.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pymunk
import rerun as rr
from pymunk.space_debug_draw_options import SpaceDebugColor

from imagine_phys.viz import palette as pal

#: Half-length of the tick drawn at a contact point (arena units; Chipmunk's own ticks are 4 pixels: huge here).
COLLISION_TICK = 0.03
ANCHORED = (pymunk.PivotJoint, pymunk.PinJoint, pymunk.SlideJoint, pymunk.DampedSpring)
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


def rgba(color: Sequence[float]) -> Color:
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

    # ------------------------------------------------------------------------------------------------ capture
    def capture(self, space: pymunk.Space) -> DrawFrame:
        """Draw the whole Space through Chipmunk's traversal (shapes, contact points); constraints by this module."""
        self._frame = DrawFrame()
        space.debug_draw(self)
        self._draw_constraints(space.constraints)
        return self._frame

    def capture_static(self, shapes: Iterable[pymunk.Shape]) -> DrawFrame:
        """Draw the given shapes of static bodies (e.g. one arena's walls, from ``shapes_in_region(...,
        static=True)``): their geometry never moves, so it is logged once."""
        self._frame = frame = DrawFrame()
        ox, oy = self.origin
        for shape in shapes:
            body, color = shape.body, rgba(super().color_for_shape(shape))
            if body is None:  # a shape not attached to a body has no pose to draw
                continue
            if isinstance(shape, pymunk.Segment):
                (ax, ay), (bx, by) = body.local_to_world(shape.a), body.local_to_world(shape.b)
                frame.segments.append((ax - ox, ay - oy, bx - ox, by - oy))
                frame.segment_colors.append(color)
            elif isinstance(shape, pymunk.Circle):
                x, y = body.local_to_world(shape.offset)
                frame.circles.append((x - ox, y - oy, shape.radius))
                frame.circle_colors.append(color)
            elif isinstance(shape, pymunk.Poly):
                verts = [body.local_to_world(v) for v in shape.get_vertices()]
                frame.polygons.append(np.array([[v[0] - ox, v[1] - oy] for v in [*verts, verts[0]]], np.float32))
                frame.polygon_colors.append(color)
        return frame

    # ------------------------------------------------------------------------------------------------ pymunk hooks
    def color_for_shape(self, shape: pymunk.Shape) -> SpaceDebugColor:
        """Chipmunk asks this before drawing each shape: remember whether to skip it (static)."""
        self._skip_shape = is_static(shape) and not self.include_static
        return super().color_for_shape(shape)

    def draw_circle(
        self, pos: pymunk.Vec2d, angle: float, radius: float, outline_color: SpaceDebugColor,
        fill_color: SpaceDebugColor,
    ) -> None:
        """A circle shape: a ring plus a tick showing its rotation."""
        if self._skip_shape:
            return
        frame, color = self._frame, rgba(fill_color)
        x, y = pos[0], pos[1]
        frame.circles.append((x, y, radius))
        frame.circle_colors.append(color)
        frame.segments.append((x, y, x + radius * math.cos(angle), y + radius * math.sin(angle)))
        frame.segment_colors.append(color)

    def draw_segment(self, a: pymunk.Vec2d, b: pymunk.Vec2d, color: SpaceDebugColor) -> None:
        """A thin segment: Chipmunk uses it for contact points (segment shapes come as fat segments)."""
        if rgba(color) == rgba(self.collision_point_color):
            self._add_collision((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, b[0] - a[0], b[1] - a[1])
        elif not self._skip_shape:
            self._frame.segments.append((a[0], a[1], b[0], b[1]))
            self._frame.segment_colors.append(rgba(color))

    def draw_fat_segment(
        self, a: pymunk.Vec2d, b: pymunk.Vec2d, radius: float, outline_color: SpaceDebugColor,
        fill_color: SpaceDebugColor,
    ) -> None:
        """A segment shape (its centre line)."""
        if not self._skip_shape:
            self._frame.segments.append((a[0], a[1], b[0], b[1]))
            self._frame.segment_colors.append(rgba(fill_color))

    def draw_polygon(
        self, verts: Sequence[pymunk.Vec2d], radius: float, outline_color: SpaceDebugColor,
        fill_color: SpaceDebugColor,
    ) -> None:
        """A polygon shape, as a closed strip."""
        if not self._skip_shape:
            self._frame.polygons.append(np.array([[v[0], v[1]] for v in [*verts, verts[0]]], dtype=np.float32))
            self._frame.polygon_colors.append(rgba(fill_color))

    def draw_dot(self, size: float, pos: pymunk.Vec2d, color: SpaceDebugColor) -> None:
        """Chipmunk draws dots only for constraints, which this drawer draws itself."""

    # ------------------------------------------------------------------------------------------------ helpers
    def _add_collision(self, x: float, y: float, nx: float, ny: float) -> None:
        """A contact point as a short tick along the normal."""
        norm = math.hypot(nx, ny)
        if norm == 0.0:
            nx, ny, norm = 1.0, 0.0, 1.0
        dx, dy = COLLISION_TICK * nx / norm, COLLISION_TICK * ny / norm
        self._frame.collisions.append((x - dx, y - dy, x + dx, y + dy))

    def _draw_constraints(self, constraints: Iterable[pymunk.Constraint]) -> None:
        """Anchored constraints as strips A → anchor A → anchor B → B; grasp joints apart from drives."""
        ox, oy = self.origin
        for c in constraints:
            if not isinstance(c, ANCHORED):
                continue
            a, b = c.a, c.b
            xa, ya, ca, sa = _pose(a)
            xb, yb, cb, sb = _pose(b)
            (lax, lay), (lbx, lby) = c.anchor_a, c.anchor_b
            strip = (xa - ox, ya - oy, xa + ca * lax - sa * lay - ox, ya + sa * lax + ca * lay - oy,
                     xb + cb * lbx - sb * lby - ox, yb + sb * lbx + cb * lby - oy, xb - ox, yb - oy)
            dynamic = a.body_type == pymunk.Body.DYNAMIC and b.body_type == pymunk.Body.DYNAMIC
            (self._frame.joints if dynamic else self._frame.drives).append(strip)


# ---------------------------------------------------------------------------------------------------- sending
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
