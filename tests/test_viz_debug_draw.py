"""The pymunk debug-draw back-end: Chipmunk's traversal and the per-arena path agree, joints come and go."""

from __future__ import annotations

import gc

import numpy as np
import pymunk
import pytest

from imagine_phys.envs.kinds import Kind
from imagine_phys.envs.physics_sim import PhysicsSim
from imagine_phys.viz.debug_draw import DrawFrame, RerunDebugDraw, arena_bb, shapes_in_region

HALF = 1.7  # arena half-width plus walls and a margin


def grasping_sim(num_arenas: int) -> PhysicsSim:
    """Arenas where the agent walks up into an animal with the gripper closed (it grasps it)."""
    sim = PhysicsSim(num_arenas)
    pos = np.broadcast_to(np.array([[0.5, 0.0], [-0.6, 0.6], [-0.6, -0.6]]), (num_arenas, 3, 2))
    kinds = np.full((num_arenas, 3), int(Kind.ANIMAL))
    sim.reset_arenas(np.arange(num_arenas), pos.copy(), np.full((num_arenas, 3), 0.25), kinds)
    return sim


def step(sim: PhysicsSim, dx: float, dy: float, closed: bool, times: int = 1) -> None:
    for _ in range(times):
        sim.step(np.tile([dx, dy, 1.0 if closed else -1.0], (sim.num_arenas, 1)))


def as_arrays(frame: DrawFrame) -> dict[str, np.ndarray]:
    return {name: np.asarray(getattr(frame, name), dtype=np.float64)
            for name in ("circles", "segments", "joints", "drives")}


def test_traversal_and_shape_path_agree() -> None:
    sim = grasping_sim(1)
    step(sim, 1.0, 0.0, True, 4)
    assert sim.held[0] == 0
    drawer = RerunDebugDraw()
    chipmunk = as_arrays(drawer.capture(sim.space))
    direct = as_arrays(drawer.capture_shapes(shapes_in_region(sim.space, arena_bb((0, 0), HALF))))
    for name, value in chipmunk.items():
        np.testing.assert_allclose(direct[name], value, atol=1e-9, err_msg=name)
    assert chipmunk["circles"].shape == (4, 3)  # agent + 3 objects; the static walls are skipped
    np.testing.assert_allclose(chipmunk["circles"][1:, :2], sim.obj_pos[0])
    np.testing.assert_allclose(chipmunk["circles"][1:, 2], sim.obj_size[0] / 2)


def test_one_arena_of_many_in_arena_coordinates() -> None:
    alone, many = grasping_sim(1), grasping_sim(6)
    step(alone, 1.0, 0.3, True, 6)
    step(many, 1.0, 0.3, True, 6)
    origin = many.origins[4]
    frame = RerunDebugDraw(origin).capture_shapes(shapes_in_region(many.space, arena_bb(origin, HALF)))
    reference = RerunDebugDraw().capture(alone.space)
    for name, value in as_arrays(reference).items():
        np.testing.assert_allclose(as_arrays(frame)[name], value, atol=1e-9, err_msg=name)
    assert len(frame.circles) == 4  # nothing from the other five arenas


def test_grasp_joint_while_held_only() -> None:
    sim = grasping_sim(1)
    drawer = RerunDebugDraw()
    shapes = shapes_in_region(sim.space, arena_bb((0, 0), HALF))
    assert drawer.capture_shapes(shapes).joints == []
    step(sim, 1.0, 0.0, True, 4)
    frame = drawer.capture_shapes(shapes)
    assert sim.held[0] == 0 and len(frame.joints) == 1 and len(frame.drives) == 1
    joint = np.asarray(frame.joints[0]).reshape(4, 2)
    np.testing.assert_allclose(joint[0], sim.agent_pos[0], atol=1e-9)
    np.testing.assert_allclose(joint[3], sim.obj_pos[0, 0], atol=1e-9)
    gc.disable()  # removed joints linger in body.constraints until collected: they must not be drawn
    try:
        step(sim, 0.0, 0.0, False)
        assert sim.held[0] == -1
        assert drawer.capture_shapes(shapes).joints == []
        assert RerunDebugDraw().capture(sim.space).joints == []
    finally:
        gc.enable()


def test_static_capture_has_the_walls() -> None:
    sim = grasping_sim(1)
    walls = shapes_in_region(sim.space, arena_bb((0, 0), HALF), static=True)
    frame = RerunDebugDraw(include_static=True).capture_shapes(walls)
    segments = np.asarray(frame.segments).reshape(-1, 2, 2)
    assert len(segments) == 4 and frame.circles == []
    inner = sim.config.arena_half_width + sim.config.wall_thickness / 2
    np.testing.assert_allclose(np.sort(np.abs(segments).max(axis=(1, 2))), inner + sim.config.wall_thickness / 2)


@pytest.mark.parametrize("path", ["traversal", "shapes"])
def test_polygons_segments_and_rotation(path: str) -> None:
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
    disc = pymunk.Circle(wheel, 0.3)
    disc.mass = 1.0
    space.add(box, poly, rod, seg, wheel, disc)
    drawer = RerunDebugDraw()
    frame = drawer.capture(space) if path == "traversal" else drawer.capture_shapes(list(space.shapes))
    polygon = frame.polygons[0]
    assert polygon.shape == (5, 2) and np.allclose(polygon[0], polygon[-1])
    np.testing.assert_allclose(np.sort(polygon[:4, 0]), [0.9, 0.9, 1.1, 1.1], atol=1e-6)  # rotated a quarter turn
    segments = np.asarray(frame.segments)
    assert any(np.allclose(s, [-1.0, 0.0, -0.5, 0.0]) for s in segments)
    assert any(np.allclose(s, [0.0, 0.0, -0.3, 0.0], atol=1e-9) for s in segments)  # the wheel's tick, half a turn


def test_collision_points_when_asked() -> None:
    sim = grasping_sim(1)
    step(sim, 1.0, 0.0, False, 3)  # push the object without grasping
    shapes = shapes_in_region(sim.space, arena_bb((0, 0), HALF))
    assert RerunDebugDraw().capture_shapes(shapes).collisions == []
    ticks = RerunDebugDraw(collision_points=True).capture_shapes(shapes).collisions
    chipmunk = RerunDebugDraw(collision_points=True).capture(sim.space).collisions
    assert ticks and len(ticks) == len(chipmunk)
    centre = np.asarray(ticks).reshape(-1, 2, 2).mean(axis=1)
    between = (sim.agent_pos[0] + sim.obj_pos[0, 0]) / 2
    assert np.linalg.norm(centre - between, axis=1).min() < 0.15
