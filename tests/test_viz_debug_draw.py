"""The debug-draw layer: the per-step tracer draws what Chipmunk's own traversal draws, row by row."""

from __future__ import annotations

import gc

import numpy as np
import pymunk
import pytest

from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.physics_sim import PhysicsSim
from imagine_phys.scene.kinds import Kind
from imagine_phys.viz.debug_draw import DrawFrame, RerunDebugDraw, arena_bb, shapes_in_region
from imagine_phys.viz.physics_columns import FrameColumns
from imagine_phys.viz.space_trace import SpaceTrace, SpaceTracer

HALF = 1.7  # arena half-width plus walls and a margin
KINDS = ("circles", "segments", "joints", "drives")


def grasping_sim(num_arenas: int, config: PhysicsConfig | None = None) -> PhysicsSim:
    """Arenas where the agent walks up into an animal with the gripper closed (it grasps it)."""
    sim = PhysicsSim(num_arenas, config=config)
    pos = np.broadcast_to(np.array([[0.5, 0.0], [-0.6, 0.6], [-0.6, -0.6]]), (num_arenas, 3, 2))
    kinds = np.full((num_arenas, 3), int(Kind.ANIMAL))
    sim.reset_arenas(np.arange(num_arenas), pos.copy(), np.full((num_arenas, 3), 0.25), kinds)
    return sim


def step(sim: PhysicsSim, dx: float, dy: float, closed: bool, times: int = 1) -> None:
    for _ in range(times):
        sim.step(np.tile([dx, dy, 1.0 if closed else -1.0], (sim.num_arenas, 1)))


def frame_arrays(frame: DrawFrame) -> dict[str, np.ndarray]:
    """A traversal's primitives, each kind sorted (the traversal's shape order is Chipmunk's)."""
    shapes = {"circles": 3, "segments": 4, "joints": 8, "drives": 8}
    return {k: _sorted(np.asarray(getattr(frame, k), dtype=np.float64).reshape(-1, shapes[k])) for k in KINDS}


def row_arrays(cols: FrameColumns, row: int) -> dict[str, np.ndarray]:
    """Row ``row`` of traced columns, in the shape of :func:`frame_arrays`."""
    out = {}
    for kind, counts, width in (("circles", cols.circle_counts, 3), ("segments", cols.segment_counts, 4),
                                ("joints", cols.joint_counts, 8), ("drives", cols.drive_counts, 8)):
        start = int(counts[:row].sum())
        out[kind] = _sorted(getattr(cols, kind)[start : start + counts[row]].reshape(-1, width).astype(np.float64))
    return out


def _sorted(a: np.ndarray) -> np.ndarray:
    return a[np.lexsort(a.T[::-1])] if len(a) else a


def assert_same(traced: dict[str, np.ndarray], reference: dict[str, np.ndarray], what: str) -> None:
    for kind in KINDS:
        assert traced[kind].shape == reference[kind].shape, (what, kind)
        np.testing.assert_allclose(traced[kind], reference[kind], atol=2e-6, err_msg=f"{what}: {kind}")


def test_trace_draws_what_the_traversal_draws_through_grasp_release_and_growth() -> None:
    sim = grasping_sim(1)
    tracer = SpaceTracer(sim, arena_bb((0, 0), HALF))
    script = [(1.0, 0.0, True)] * 5 + [(-0.5, 0.8, True)] * 4 + [(0.3, 0.0, False)] * 3 + [(0.9, -0.4, True)] * 4
    frames = []
    for t, (dx, dy, closed) in enumerate(script):
        if t == 10:
            sim._resize(0, 1, 0.4)  # a growth event: the radius changes between two steps
        step(sim, dx, dy, closed)
        tracer.capture()
        frames.append(frame_arrays(RerunDebugDraw().capture(sim.space)))
    cols = SpaceTrace.columns(tracer.take())
    assert len(cols) == len(script)
    for row, reference in enumerate(frames):
        assert_same(row_arrays(cols, row), reference, f"row {row}")
    joints = cols.joint_counts.tolist()
    assert 1 in joints[:9] and 0 in joints[9:12], joints  # held while closed, gone once the gripper opens
    assert row_arrays(cols, 15)["circles"][:, 2].max() == pytest.approx(0.2)  # the grown radius, read after the event


def test_one_arena_of_many_in_arena_coordinates() -> None:
    alone, many = grasping_sim(1), grasping_sim(6)
    origin = many.origins[4]
    tracer = SpaceTracer(many, arena_bb(origin, HALF), origin)
    for _ in range(6):
        step(alone, 1.0, 0.3, True)
        step(many, 1.0, 0.3, True)
        tracer.capture()
    cols = SpaceTrace.columns(tracer.take())
    assert_same(row_arrays(cols, 5), frame_arrays(RerunDebugDraw().capture(alone.space)), "arena 4 of 6")
    assert cols.circle_counts.tolist() == [4] * 6  # the agent and 3 objects; nothing from the other five arenas


def test_one_arena_of_a_simulation_of_several_spaces() -> None:
    """Arena 4 of 6 in Spaces of 4 arenas (it is arena 0 of the second): traced through ``arena_space``, across a
    snapshot that rebuilds every Space, it draws what a lone arena's traversal draws."""
    alone, many = grasping_sim(1), grasping_sim(6, PhysicsConfig(arenas_per_space=4))
    assert len(many.spaces) == 2
    with pytest.raises(ValueError, match="spaces"):
        _ = many.space
    source = many.arena_space(4)
    assert source.space is many.spaces[1]
    origin = many.origins[4]
    tracer = SpaceTracer(source, arena_bb(origin, HALF), origin)
    for t in range(6):
        if t == 3:
            alone.snapshot()
            many.snapshot()
            assert source.space is many.spaces[1]  # the new Space
        step(alone, 1.0, 0.3, True)
        step(many, 1.0, 0.3, True)
        tracer.capture()
    parts = tracer.take()
    assert len(parts) == 2  # planned afresh after the rebuild
    cols = SpaceTrace.columns(parts)
    assert_same(row_arrays(cols, 5), frame_arrays(RerunDebugDraw().capture(alone.space)), "arena 4 of 6, 2 Spaces")
    assert cols.circle_counts.tolist() == [4] * 6
    assert cols.joint_counts.tolist()[-1] == 1  # the grasp


def test_removed_joints_are_not_drawn() -> None:
    sim = grasping_sim(1)
    tracer = SpaceTracer(sim, arena_bb((0, 0), HALF))
    tracer.capture()
    step(sim, 1.0, 0.0, True, 4)
    tracer.capture()
    assert sim.held[0] == 0
    gc.disable()  # removed joints linger in body.constraints until collected: they must not be drawn
    try:
        step(sim, 0.0, 0.0, False)
        assert sim.held[0] == -1
        tracer.capture()
        assert RerunDebugDraw().capture(sim.space).joints == []
    finally:
        gc.enable()
    cols = SpaceTrace.columns(tracer.take())
    assert cols.joint_counts.tolist() == [0, 1, 0] and cols.drive_counts.tolist() == [1, 1, 1]
    joint = cols.joints[0]  # agent centre → pivot → pivot → object centre, at the row it was held
    np.testing.assert_allclose(joint[3], cols.circles[4 + 1, :2], atol=1e-6)


def test_a_rebuilt_space_is_planned_afresh() -> None:
    sim = grasping_sim(1)
    tracer = SpaceTracer(sim, arena_bb((0, 0), HALF))
    step(sim, 1.0, 0.0, True, 3)
    tracer.capture()
    sim.snapshot()  # rebuilds the Space: every body and shape is new
    step(sim, 1.0, 0.0, True)
    tracer.capture()
    parts = tracer.take()
    assert len(parts) == 2 and parts[0].plan is not parts[1].plan
    cols = SpaceTrace.columns(parts)
    assert_same(row_arrays(cols, 1), frame_arrays(RerunDebugDraw().capture(sim.space)), "after the rebuild")


def test_static_capture_has_the_walls() -> None:
    sim = grasping_sim(1)
    walls = shapes_in_region(sim.space, arena_bb((0, 0), HALF), static=True)
    frame = RerunDebugDraw(include_static=True).capture_static(walls)
    segments = np.asarray(frame.segments).reshape(-1, 2, 2)
    assert len(segments) == 4 and frame.circles == []
    inner = sim.config.arena_half_width + sim.config.wall_thickness / 2
    np.testing.assert_allclose(np.sort(np.abs(segments).max(axis=(1, 2))), inner + sim.config.wall_thickness / 2)


def plain_space() -> pymunk.Space:
    space = pymunk.Space()
    box = pymunk.Body()
    box.position, box.angle = (1.0, 2.0), np.pi / 2
    poly = pymunk.Poly.create_box(box, (0.4, 0.2))
    poly.mass = 1.0
    rod = pymunk.Body()
    rod.position = (-1.0, 0.0)
    seg = pymunk.Segment(rod, (0.0, 0.0), (0.5, 0.0), 0.02)
    seg.mass = 1.0
    wheel = pymunk.Body()
    wheel.angle = np.pi
    disc = pymunk.Circle(wheel, 0.3, offset=(0.1, 0.0))
    disc.mass = 1.0
    space.add(box, poly, rod, seg, wheel, disc, pymunk.PinJoint(box, wheel, (0.1, 0.0), (0.0, 0.2)))
    return space


def test_plain_space_polygons_segments_rotation_and_pins() -> None:
    space = plain_space()
    tracer = SpaceTracer(space)
    tracer.capture()
    space.step(0.05)
    tracer.capture()
    cols = SpaceTrace.columns(tracer.take())
    frame = RerunDebugDraw().capture(space)
    assert_same(row_arrays(cols, 1), frame_arrays(frame), "plain Space")
    polygon = cols.polygons[1]
    assert polygon.shape == (5, 2) and np.allclose(polygon[0], polygon[-1])
    np.testing.assert_allclose(np.sort(polygon[:4].ravel()), np.sort(np.asarray(frame.polygons[0][:4]).ravel()),
                               atol=1e-6)
    first = row_arrays(cols, 0)["segments"]
    assert any(np.allclose(s, [-1.0, 0.0, -0.5, 0.0]) for s in first)  # the rod, before any step
    assert any(np.allclose(s, [-0.1, 0.0, -0.4, 0.0], atol=1e-6) for s in first)  # the wheel's tick, half a turn


def test_collision_points_in_the_traversal() -> None:
    sim = grasping_sim(1)
    step(sim, 1.0, 0.0, False, 3)  # push the object without grasping
    assert RerunDebugDraw().capture(sim.space).collisions == []
    ticks = RerunDebugDraw(collision_points=True).capture(sim.space).collisions
    assert ticks
    centre = np.asarray(ticks).reshape(-1, 2, 2).mean(axis=1)
    between = (sim.agent_pos[0] + sim.obj_pos[0, 0]) / 2
    assert np.linalg.norm(centre - between, axis=1).min() < 0.15
    cols = FrameColumns.from_frames([RerunDebugDraw(collision_points=True).capture(sim.space), None])
    assert cols.collision_counts.tolist() == [len(ticks), 0] and cols.circle_counts.tolist() == [4, 0]


def test_a_space_without_circles_or_constraints() -> None:
    space = pymunk.Space()
    box = pymunk.Body()
    poly = pymunk.Poly.create_box(box, (0.4, 0.2))
    poly.mass = 1.0
    space.add(box, poly)
    tracer = SpaceTracer(space)
    for _ in range(3):
        tracer.capture()
        space.step(0.05)
    cols = SpaceTrace.columns(tracer.take())
    assert cols.circle_counts.tolist() == [0, 0, 0] and cols.polygon_counts.tolist() == [1, 1, 1]
    assert cols.joint_counts.sum() == 0 and cols.drive_counts.sum() == 0
