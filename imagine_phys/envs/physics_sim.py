"""The physics backend: N Playground arenas as rigid bodies in pymunk Spaces, a block of arenas per Space
(docs/physics.md).

Design (the measurements behind each choice are in ``scripts/bench_physics_layouts.py`` →
``docs/results/bench_physics_layouts.json``, ``scripts/bench_envs.py`` → ``docs/results/bench_envs.json`` and
``scripts/physics_invariants.py`` → ``docs/results/physics_invariants.json``):

- **Many arenas per Space, in blocks.** Arena ``i`` sits at a fixed origin on a grid (``arena_columns`` per row,
  ``arena_spacing`` apart), so far apart that no shape of one arena ever touches a shape of another. Public
  positions are relative to the arena's origin. The origin depends on ``i`` only. The arenas are cut into
  contiguous blocks of ``arenas_per_space`` (the last one may be shorter), each simulated by a :class:`SpaceBlock`
  in a pymunk Space of its own, at the arenas' usual origins: a Space's cost per arena grows with the arenas it
  holds (its hash table, arbiter set and body arrays outgrow the caches), and separate Spaces can be stepped at the
  same time. :class:`PhysicsSim` owns the public arrays; each block reads and writes its rows of them through numpy
  views (row slices), so nothing is copied between blocks and the simulation.
- **Threads.** With ``threads`` = T > 1 the calling thread and a pool of T - 1 threads step the blocks, each taking
  the next block not yet taken until none is left; a block's whole env step (releases, state I/O, substeps, grasps,
  growth) runs in the thread that took it. Chipmunk runs through cffi, which releases the GIL for the
  duration of ``cpSpaceStep`` and of the batched reads and writes, so the substeps of different Spaces run in
  parallel; the Python and numpy work of a block (a small share: per-body Python work happens only on events) takes
  turns on the GIL. Blocks never share a Python or Chipmunk object, and write disjoint rows.
- **Arena i of N is a lone arena.** Chipmunk's sequential-impulse solver gives results that depend on the order in
  which it solves contacts, and its default bounding-box tree reports an arena's contact pairs in an order that
  depends on every other arena of its Space (measured: arena i of 24 leaves a lone arena by ~1e-4 at some contact
  events, then diverges). The default ``broadphase="hash"`` makes that order a function of the arena alone: a
  spatial hash is installed before any shape is added, with cells ``arena_spacing / 2`` wide so that each arena
  covers 2 × 2 cells and no two arenas share one; its cell table has a size (one of Chipmunk's primes, chosen per
  Space from its arenas' cells) at which no two cells of one arena share a bin; and its table of shapes is grown
  once, with dummy shapes added and removed, beyond every shape id, so that Chipmunk visits the shapes of each arena
  in the order they were added. Constraints keep the order [drive, grasp] in each arena (below). What is left is
  rounding: an arena's positions are its origin plus its arena coordinates, which rounds differently at different
  origins (below 2e-11 after 300 random steps); ``arena_origin_offset`` = 1028 puts every arena in one binade, and
  then arena i of N is bit-identical to a lone arena whatever the other arenas do (tested). Since an arena keeps its
  origin whichever block holds it, neither ``arenas_per_space`` nor ``threads`` changes any result with the hash
  (tested bit-identical to one Space on one thread, at any ``arena_origin_offset``); with the tree, each Space's
  tree holds only its block, so ``arenas_per_space`` changes the results (``threads`` still does not).
- **Walls**: four static rounded segments per arena with inner faces at ±``arena_half_width``, ``wall_thickness``
  thick — far more than anything travels in a substep, so nothing tunnels.
- **Agent**: a dynamic disc with infinite moment (it never spins) dragged by a kinematic *control body* through a
  force-limited PivotJoint with ``max_bias = 0`` (Chipmunk's "tank" pattern): the control body moves at
  ``move_scale · a[0:2] / step_duration`` and the joint matches the agent's velocity to it with at most
  ``agent_max_force``, so walls and stuck objects stop the agent. The tank demo's second joint, a GearJoint, only
  steers rotation; with an infinite moment there is none to steer (and one constraint less per arena is faster).
- **Objects**: dynamic circles of diameter ``size``, mass = ``object_density`` × area. Floor friction is
  ``Space.damping``; gravity is 0 (top-down world).
- **Gripper** (a level: closed iff ``a[2] > 0``): opening releases before the physics runs; closing while the agent
  touches an object (contact rule below) and nothing is held attaches the object whose surface is nearest, after
  the physics runs, with a PivotJoint pinning the object's centre to a point fixed in the agent's frame
  (``collide_bodies=False``). The held object keeps its mass and inertia and still collides with walls and other
  objects. A circle's own rotation is invisible, so no GearJoint is added: one grasp constraint per arena also keeps
  Chipmunk's constraint order within each arena independent of the other arenas' grasps and releases (with two
  joints per grasp, swap-removals reorder them and the other arenas' trajectories change).
- **Contact rule**: two bodies touch when their centre distance is below the mean of their diameters plus
  ``contact_margin``; evaluated in numpy on the state after the substeps, for a block's arenas at once. The solver
  is what makes and keeps those contacts, so growth is collision-driven without one Python callback per contact.
- **Growth** (biology from :data:`imagine_phys.scene.kinds.GROWS_WITH`): after the substeps each living object grows
  by ``growth_increment`` for every touching supply that feeds it, capped at ``max_size``. The circle is resized in
  place and its density re-assigned so its mass follows; the overlap this creates (``growth_increment / 2`` per
  supply) is resolved by the solver during the next env step. Supplies are not consumed.
- **Snapshots and pickling** (``pickle``, ``copy.deepcopy``, a pickled gymnasium env) store the state as numpy
  arrays, per arena (every body's position, velocity, angle and spin, sizes, kinds, gripper, the grasp offsets), and
  rebuild the Spaces from them in the canonical order; the format does not depend on the blocks. Chipmunk's
  warm-start caches (accumulated contact and joint impulses) are not kept, and a copy without them drifts from the
  original (pymunk's own pickle of a Space: by up to 0.7 after 300 random-action steps, measured), so taking a
  snapshot also rebuilds the original: both then continue bit-identically.
- **Batched state I/O** through ``pymunk.batch``: per block, one ``set_space_bodies`` before and one
  ``get_space_bodies`` after the substeps, mapped to arenas by body id; no per-body Python attribute access on the
  hot path. Per-body Python work happens only on events (grasp, release, growth, a size change at reset).
"""

from __future__ import annotations

import math
import os
import pickle
import threading
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pb

from imagine_phys.envs.backend import contact_matrix, in_contact
from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.scene.kinds import GROWS_WITH, Kind

_POS_VEL = pb.BodyFields.POSITION | pb.BodyFields.VELOCITY
#: What is read after every step: a row per body ``[angle, x, y, vx, vy]`` (pymunk.batch's field order).
_READ = pb.BodyFields.ANGLE | pb.BodyFields.POSITION | pb.BodyFields.VELOCITY
_ANGULAR = pb.BodyFields.ANGLE | pb.BodyFields.ANGULAR_VELOCITY
_SNAPSHOT_VERSION = 2


#: Chipmunk's hash-table sizes (``prime.h``): a table asked for ``n`` cells gets the first of these >= n.
CHIPMUNK_PRIMES = (5, 13, 23, 47, 97, 193, 389, 769, 1543, 3079, 6151, 12289, 24593, 49157, 98317, 196613, 393241,
                   786433, 1572869, 3145739, 6291469, 12582917, 25165843, 50331653, 100663319, 201326611)
#: Cells of the spatial hash per arena, at least (the table is about twice as large as the cells in use).
HASH_CELLS_PER_ARENA = 8


def arena_origins(num_arenas: int, config: PhysicsConfig) -> np.ndarray:
    """(N, 2) world position of each arena's centre: a grid ``arena_columns`` wide, independent of N."""
    idx = np.arange(num_arenas)
    grid = np.stack([idx % config.arena_columns, idx // config.arena_columns], axis=-1) * config.arena_spacing
    return grid + config.arena_origin_offset


def hash_bins(cell_x: np.ndarray, cell_y: np.ndarray, size: int) -> np.ndarray:
    """Chipmunk's spatial-hash bin of integer cells: ``(x·1640531513 ^ y·2654435789) mod size`` in uint64."""
    x = cell_x.astype(np.int64).astype(np.uint64)
    y = cell_y.astype(np.int64).astype(np.uint64)
    return (x * np.uint64(1640531513) ^ y * np.uint64(2654435789)) % np.uint64(size)


def hash_table_size(origins: np.ndarray, config: PhysicsConfig) -> int:
    """The smallest of Chipmunk's table sizes, at least ``HASH_CELLS_PER_ARENA`` per arena, at which no two of an
    arena's 2 × 2 cells share a bin (then an arena's contact pairs come out in an order fixed by the arena alone)."""
    cell, half = config.hash_cell, config.arena_extent / 2
    low = np.floor((origins - half) / cell).astype(np.int64)
    high = np.floor((origins + half) / cell).astype(np.int64)
    if not (high - low == 1).all():
        raise AssertionError("every arena must cover exactly 2 x 2 hash cells")
    xs = (low[:, 0, None] + np.array([0, 0, 1, 1])).ravel()
    ys = (low[:, 1, None] + np.array([0, 1, 0, 1])).ravel()
    for size in CHIPMUNK_PRIMES:
        if size < HASH_CELLS_PER_ARENA * len(origins):
            continue
        bins = np.sort(hash_bins(xs, ys, size).reshape(-1, 4), axis=1)
        if (bins[:, 1:] != bins[:, :-1]).all():
            return size
    raise ValueError(f"no spatial-hash table size separates the cells of {len(origins)} arenas")


def check_one_binade(origins: np.ndarray, config: PhysicsConfig) -> None:
    """Raise unless every arena lies inside one binade [2^k, 2^(k+1)) on both axes (for a non-zero offset)."""
    half = config.arena_extent / 2
    low, high = float(origins.min()) - half, float(origins.max()) + half
    if low <= 0 or math.floor(math.log2(low)) != math.floor(math.log2(high)):
        raise ValueError(
            f"arena_origin_offset={config.arena_origin_offset} puts the arenas across [{low}, {high}], not inside one "
            "binade [2^k, 2^(k+1)): use 0, or an offset such as 1028 with at most 4096 arenas"
        )


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the platform has one): what ``threads=0`` uses."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform (macOS, Windows)
        return os.cpu_count() or 1


def worker_threads(config: PhysicsConfig, num_blocks: int) -> int:
    """Threads that step ``num_blocks`` blocks under ``config.threads`` (0: :func:`available_cpus`): never more
    than there are blocks. 1 means the calling thread steps the blocks one after the other (no pool)."""
    wanted = config.threads if config.threads > 0 else available_cpus()
    return max(1, min(wanted, num_blocks))


def agent_touching(
    agent_pos: np.ndarray, obj_pos: np.ndarray, obj_size: np.ndarray, config: PhysicsConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(M, K) objects the agent touches by the contact rule, and their surface gaps (distance beyond touching),
    for agents (M, 2) and objects (M, K, 2) / (M, K) of the same arenas."""
    delta = obj_pos - agent_pos[:, None, :]
    dist = np.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2)
    touching = in_contact(dist, config.agent_size, obj_size, config.contact_margin)
    return touching, dist - (config.agent_size + obj_size) * 0.5


class SpaceBlock:
    """Arenas ``start .. stop - 1`` of a :class:`PhysicsSim` in one pymunk Space: the simulation's engine.

    The block's public state is its rows of the simulation's arrays (``agent_pos``, ``obj_pos``, ``obj_size``,
    ``obj_kind``, ``held``, ``gripper_closed``, the body poses): numpy views, written in place, indexed by the
    arena's position in the block (``i - start``). Everything an env step does to the block happens in
    :meth:`step`, so that blocks can be stepped in parallel threads; everything else (building, resets, snapshots)
    runs in the caller's thread. A block touches no Python or Chipmunk object of another block.

    Args:
        sim: the simulation (its config, origins and arrays are read here; nothing else is kept).
        start, stop: the block's arenas.
        revision: first value of :attr:`revision` (above every revision of the Spaces this one replaces).
    """

    def __init__(self, sim: PhysicsSim, start: int, stop: int, revision: int) -> None:
        rows = slice(start, stop)
        self.config = sim.config
        self.start, self.stop = start, stop
        self.num_arenas, self.num_objects = stop - start, sim.num_objects
        self.origins = sim.origins[rows]
        self.agent_pos = sim.agent_pos[rows]
        self.gripper_closed = sim.gripper_closed[rows]
        self.obj_pos = sim.obj_pos[rows]
        self.obj_size = sim.obj_size[rows]
        self.obj_kind = sim.obj_kind[rows]
        self.held = sim.held[rows]
        self._feeds = sim._feeds[rows]
        self._off_diagonal = ~np.eye(self.num_objects, dtype=bool)
        #: Incremented whenever this Space's shapes or constraints change (a resize, a grasp, a release).
        self.revision = revision
        self._build_space()
        self._bind_buffers()

    # ------------------------------------------------------------------------------------------------ building
    def _build_space(self) -> None:
        cfg = self.config
        space = pymunk.Space()
        if cfg.broadphase == "hash":  # before any shape is added: static shapes keep their insertion order in cells
            space.use_spatial_hash(cfg.hash_cell, hash_table_size(self.origins, cfg))
        space.gravity = (0.0, 0.0)
        space.damping = cfg.damping
        space.iterations = cfg.solver_iterations
        space.collision_slop = cfg.collision_slop
        space.collision_bias = cfg.collision_bias
        self.space = space
        self._agents: list[pymunk.Body] = []
        self._controls: list[pymunk.Body] = []
        self._obj_bodies: list[list[pymunk.Body]] = []
        self._obj_shapes: list[list[pymunk.Circle]] = []
        self._grasp: list[pymunk.PivotJoint | None] = [None] * self.num_arenas
        # All drive joints are added before any grasp joint and never removed: Chipmunk's swap-removal of grasp
        # joints then only ever moves grasp joints, and each arena's constraint order stays [drive, grasp].
        for origin in self.origins:
            self._build_arena((float(origin[0]), float(origin[1])))
        self._grow_shape_table()

    def _grow_shape_table(self) -> None:
        """Grow the hash's table of dynamic shapes beyond every shape id, with dummies added and removed again.

        Chipmunk visits the dynamic shapes in the order of their bins in that table (id modulo its size): when some id
        exceeds the size, the order of one arena's shapes wraps around differently for different N. A table only
        grows (to a size above its entry count), so a peak of ``max id + 1`` entries makes every bin hold one id."""
        space = self.space
        top = max(shape._hashid for shape in space.shapes)
        dynamic = sum(1 for shape in space.shapes
                      if shape.body is not None and shape.body.body_type != pymunk.Body.STATIC)
        if top + 1 <= dynamic:
            return
        holder = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        holder.position = (-1.0e4, -1.0e4)  # far from every arena; removed before any step
        dummies = [pymunk.Circle(holder, 0.1) for _ in range(top + 1 - dynamic)]
        space.add(holder, *dummies)
        space.remove(*dummies, holder)

    def _build_arena(self, origin: tuple[float, float]) -> None:
        cfg, space = self.config, self.space
        ox, oy = origin
        r = cfg.wall_thickness / 2
        c = cfg.arena_half_width + r  # centre line of each wall segment: its inner face is at ±arena_half_width
        length = c + r  # long enough for neighbouring walls to overlap at the corners
        for (ax, ay), (bx, by) in (
            ((-length, c), (length, c)),
            ((-length, -c), (length, -c)),
            ((c, -length), (c, length)),
            ((-c, -length), (-c, length)),
        ):
            wall = pymunk.Segment(space.static_body, (ox + ax, oy + ay), (ox + bx, oy + by), r)
            wall.friction, wall.elasticity = cfg.friction, cfg.elasticity
            space.add(wall)
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = origin
        agent = pymunk.Body(cfg.agent_mass, float("inf"))  # infinite moment: the agent never spins
        agent.position = origin
        disc = pymunk.Circle(agent, cfg.agent_size / 2)  # massless shape: the body keeps its mass and moment
        disc.friction, disc.elasticity = cfg.friction, cfg.elasticity
        drive = pymunk.PivotJoint(control, agent, (0.0, 0.0), (0.0, 0.0))
        drive.max_bias, drive.max_force = cfg.agent_max_bias, cfg.agent_max_force
        space.add(control, agent, disc, drive)
        bodies, shapes = [], []
        for _ in range(self.num_objects):
            body = pymunk.Body()
            body.position = origin
            shape = pymunk.Circle(body, PhysicsSim.obj_size_built / 2)  # matches the initial obj_size
            shape.density, shape.friction, shape.elasticity = cfg.object_density, cfg.friction, cfg.elasticity
            space.add(body, shape)
            bodies.append(body)
            shapes.append(shape)
        self._agents.append(agent)
        self._controls.append(control)
        self._obj_bodies.append(bodies)
        self._obj_shapes.append(shapes)

    def _bind_buffers(self) -> None:
        """Map native body order (what ``pymunk.batch`` reads and writes) to arena rows."""
        ids_buf = pb.Buffer()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, ids_buf)
        ids = np.frombuffer(ids_buf.int_buf(), dtype=np.uintp)
        row_of = {int(body_id): row for row, body_id in enumerate(ids)}
        self._row_of_body_id = row_of
        self._row_agent = np.array([row_of[b.id] for b in self._agents], dtype=np.intp)
        self._row_ctrl = np.array([row_of[b.id] for b in self._controls], dtype=np.intp)
        self._row_obj = np.array([[row_of[b.id] for b in bs] for bs in self._obj_bodies], dtype=np.intp)
        self._rows_of_arena = np.concatenate([self._row_agent[:, None], self._row_ctrl[:, None], self._row_obj], 1)
        self.num_rows = len(ids)
        self._get_buf = pb.Buffer()
        self._io = np.zeros((self.num_rows, 4))  # [x, y, vx, vy] per native row, world frame
        self._set_buf = pb.Buffer()
        self._set_buf.set_float_buf(self._io)

    def bind_poses(self, pose: np.ndarray) -> None:
        """Write body poses into ``pose`` ((``num_rows``, 3), a view of the simulation's array) and read the state."""
        if pose.shape != (self.num_rows, 3):
            raise ValueError(f"a block of {self.num_rows} bodies needs poses ({self.num_rows}, 3), got {pose.shape}")
        self._pose = pose
        self._pose_view = pose.view()
        self._pose_view.setflags(write=False)
        self._read_state()

    def _read_state(self) -> None:
        self._get_buf.clear()
        pb.get_space_bodies(self.space, _READ, self._get_buf)
        raw = np.frombuffer(self._get_buf.float_buf(), dtype=np.float64).reshape(self.num_rows, 5)
        np.copyto(self._io, raw[:, 1:])
        np.copyto(self._pose, raw[:, :3])
        np.subtract(self._io[self._row_agent, :2], self.origins, out=self.agent_pos)
        np.subtract(self._io[self._row_obj, :2], self.origins[:, None, :], out=self.obj_pos)

    def _set_angular(self, rows: np.ndarray, values: np.ndarray | float) -> None:
        """Set ``[angle, angular velocity]`` of the bodies at native ``rows``; every other body keeps its own."""
        angular_buf = pb.Buffer()
        pb.get_space_bodies(self.space, _ANGULAR, angular_buf)
        angular = np.frombuffer(angular_buf.float_buf(), dtype=np.float64).reshape(self.num_rows, 2).copy()
        angular[rows] = values
        angular_buf = pb.Buffer()
        angular_buf.set_float_buf(angular)
        pb.set_space_bodies(self.space, _ANGULAR, angular_buf)

    # ------------------------------------------------------------------------------------------------ body poses
    @property
    def body_poses(self) -> np.ndarray:
        """(B, 3) ``[angle, x, y]`` (world frame) of every body of this Space, in ``pymunk.batch``'s order (see
        :meth:`body_row`), as read after the last step, reset or restore. Read-only, updated in place."""
        return self._pose_view

    def body_row(self, body: pymunk.Body) -> int:
        """The row of ``body`` in :attr:`body_poses` (KeyError for a body this Space does not hold)."""
        return self._row_of_body_id[body.id]

    # ------------------------------------------------------------------------------------------------ resets
    def reset(self, ids: np.ndarray, obj_pos: np.ndarray, obj_size: np.ndarray, obj_kind: np.ndarray) -> None:
        """:meth:`PhysicsSim.reset_arenas` of the block's arenas ``ids`` (positions in the block, checked)."""
        for i in ids[self.held[ids] >= 0]:
            self._release(int(i))
        for a, j in np.argwhere(obj_size != self.obj_size[ids]):
            self._resize(int(ids[a]), int(j), float(obj_size[a, j]))
        self.obj_size[ids] = obj_size
        self.obj_kind[ids] = obj_kind
        self._feeds[ids] = GROWS_WITH[obj_kind[:, :, None], obj_kind[:, None, :]] & self._off_diagonal
        self.gripper_closed[ids] = False
        self.held[ids] = -1
        origins = self.origins[ids]
        io = self._io
        io[self._row_agent[ids], :2] = origins
        io[self._row_ctrl[ids], :2] = origins
        io[self._row_obj[ids], :2] = origins[:, None, :] + obj_pos
        io[self._rows_of_arena[ids], 2:] = 0.0
        pb.set_space_bodies(self.space, _POS_VEL, self._set_buf)
        rows = self._rows_of_arena[ids]
        self._set_angular(rows, 0.0)
        self._pose[rows, 0] = 0.0
        self._pose[rows, 1:] = io[rows, :2]
        self.agent_pos[ids] = io[self._row_agent[ids], :2] - origins
        self.obj_pos[ids] = io[self._row_obj[ids], :2] - origins[:, None, :]

    # ------------------------------------------------------------------------------------------------ stepping
    def step(self, actions: np.ndarray) -> None:
        """One env step of the block's arenas with their ``actions`` (M, 3), float64, checked by the caller:
        releases, the control bodies, the substeps, the state read, grasps and growth."""
        cfg = self.config
        closed = actions[:, 2] > 0.0
        for i in np.flatnonzero((self.held >= 0) & ~closed):
            self._release(int(i))
        self.gripper_closed[...] = closed
        io = self._io
        io[self._row_ctrl, :2] = io[self._row_agent, :2]  # keeps the control body on the agent (no force: bias 0)
        io[self._row_ctrl, 2:] = actions[:, :2] * cfg.agent_speed
        pb.set_space_bodies(self.space, _POS_VEL, self._set_buf)
        dt = cfg.substep_duration
        for _ in range(cfg.substeps):
            self.space.step(dt)
        self._read_state()
        self._grasp_touching(closed)
        self._grow()

    # ------------------------------------------------------------------------------------------------ events
    def _grasp_touching(self, closed: np.ndarray) -> None:
        ids = np.flatnonzero(closed & (self.held < 0))
        if len(ids) == 0:
            return
        touching, gap = agent_touching(self.agent_pos[ids], self.obj_pos[ids], self.obj_size[ids], self.config)
        for a in np.flatnonzero(touching.any(axis=1)):
            self._attach(int(ids[a]), int(np.argmin(np.where(touching[a], gap[a], np.inf))))

    def _attach(self, i: int, k: int, offset: np.ndarray | None = None) -> None:
        # The agent never rotates, so its frame is the world frame shifted: pin the object's centre where it is.
        if offset is None:
            offset = self._io[self._row_obj[i, k], :2] - self._io[self._row_agent[i], :2]
        pivot = pymunk.PivotJoint(self._agents[i], self._obj_bodies[i][k], (offset[0], offset[1]), (0.0, 0.0))
        pivot.max_force, pivot.collide_bodies = self.config.grasp_max_force, False
        self.space.add(pivot)
        self.revision += 1
        self._grasp[i] = pivot
        self.held[i] = k

    def _release(self, i: int) -> None:
        pivot = self._grasp[i]
        if pivot is not None:
            self.space.remove(pivot)
            self.revision += 1
        self._grasp[i] = None
        self.held[i] = -1

    def _grow(self) -> None:
        cfg = self.config
        supplies = (contact_matrix(self.obj_pos, self.obj_size, cfg.contact_margin) & self._feeds).sum(axis=2)
        if not supplies.any():
            return
        grown = np.minimum(self.obj_size + cfg.growth_increment * supplies, cfg.max_size)
        for i, k in np.argwhere(grown > self.obj_size):
            self._resize(int(i), int(k), float(grown[i, k]))
            self.obj_size[i, k] = grown[i, k]

    def _resize(self, i: int, k: int, size: float) -> None:
        shape = self._obj_shapes[i][k]
        shape.unsafe_set_radius(size / 2)
        self.revision += 1
        shape.density = self.config.object_density  # re-derive the mass from the new area

    # ------------------------------------------------------------------------------------------------ snapshots
    def capture(self) -> dict[str, np.ndarray]:
        """Copies of the block's bodies and grasps, per arena and in arena coordinates: ``bodies`` (M, 2 + K, 4)
        x, y, vx, vy and ``angular`` (M, 2 + K, 2) angle, spin of the agent, the control body and the objects;
        ``grasp_anchor`` (M, 2), NaN where nothing is held."""
        rows = self._rows_of_arena
        angular_buf = pb.Buffer()
        pb.get_space_bodies(self.space, _ANGULAR, angular_buf)
        angular = np.frombuffer(angular_buf.float_buf(), dtype=np.float64).reshape(self.num_rows, 2)
        bodies = self._io[rows].copy()
        bodies[..., :2] -= self.origins[:, None, :]
        anchors = np.full((self.num_arenas, 2), np.nan)
        for i, pivot in enumerate(self._grasp):
            if pivot is not None:
                anchors[i] = tuple(pivot.anchor_a)
        return {"bodies": bodies, "angular": angular[rows].copy(), "grasp_anchor": anchors}

    def load(self, state: dict[str, Any]) -> None:
        """Set every body, size and grasp of the freshly built block from a snapshot ``state`` of the whole
        simulation (the block takes its rows)."""
        rows_of = slice(self.start, self.stop)
        size = np.asarray(state["obj_size"][rows_of], dtype=np.float64)
        for i, k in np.argwhere(size != PhysicsSim.obj_size_built):
            self._resize(int(i), int(k), float(size[i, k]))
        self.obj_size[...] = size
        self.obj_kind[...] = state["obj_kind"][rows_of]
        self.gripper_closed[...] = state["gripper_closed"][rows_of]
        self.held[...] = -1
        kinds = self.obj_kind
        self._feeds[...] = GROWS_WITH[kinds[:, :, None], kinds[:, None, :]] & self._off_diagonal
        rows = self._rows_of_arena  # (M, 2 + K): agent, control body, objects
        bodies = np.array(state["bodies"][rows_of], dtype=np.float64)
        bodies[..., :2] += self.origins[:, None, :]
        self._io[rows] = bodies
        pb.set_space_bodies(self.space, _POS_VEL, self._set_buf)
        self._set_angular(rows, state["angular"][rows_of])
        held = np.asarray(state["held"][rows_of])
        for i in np.flatnonzero(held >= 0):
            self._attach(int(i), int(held[i]), np.asarray(state["grasp_anchor"][self.start + i]))
        self._read_state()


class ArenaSpace:
    """The Space that holds one arena of a :class:`PhysicsSim`, with its body poses: what a debug draw of the arena
    reads (``space``, ``body_poses``, ``body_row``, ``space_revision``, as :class:`PhysicsSim` has them for a
    single Space). It follows the simulation: after a rebuild (a snapshot, a restore) it reads the new Space."""

    def __init__(self, sim: PhysicsSim, arena: int) -> None:
        if not 0 <= arena < sim.num_arenas:
            raise IndexError(f"arena {arena} out of range for {sim.num_arenas} arenas")
        self.sim, self.arena = sim, arena

    @property
    def block(self) -> SpaceBlock:
        """The block holding the arena now."""
        return self.sim.block_of(self.arena)

    @property
    def space(self) -> pymunk.Space:
        """The pymunk Space holding the arena (with the other arenas of its block)."""
        return self.block.space

    @property
    def origin(self) -> np.ndarray:
        """(2,) world position of the arena's centre."""
        return self.sim.origins[self.arena]

    @property
    def space_revision(self) -> int:
        """Changes whenever the Space's shapes or constraints change, or the Space is rebuilt."""
        return self.block.revision

    @property
    def body_poses(self) -> np.ndarray:
        """(B, 3) ``[angle, x, y]`` of every body of the Space (:attr:`SpaceBlock.body_poses`)."""
        return self.block.body_poses

    def body_row(self, body: pymunk.Body) -> int:
        """The row of ``body`` in :attr:`body_poses`."""
        return self.block.body_row(body)


class PhysicsSim:
    """N independent Playground arenas simulated with pymunk (implements :class:`~imagine_phys.envs.backend.Backend`).

    Args:
        num_arenas: N, the number of arenas.
        num_objects: K, objects per arena.
        config: physical parameters (:class:`PhysicsConfig` defaults when omitted); its ``arenas_per_space`` sets
            the blocks (one pymunk Space each) and ``threads`` how many threads step them.

    Until the first :meth:`reset_arenas`, each arena holds K furniture objects of size 0.2 in a row at y = 0.7.
    The public arrays (``agent_pos``, ``gripper_closed``, ``obj_pos``, ``obj_size``, ``obj_kind``, ``held``) are
    owned by the simulation and updated in place (the blocks write their rows through views).
    """

    name = "physics"
    #: Bodies block each other; a held object keeps the offset at which it was grasped.
    solid = True
    #: Diameter every object has when a Space is built (before ``reset_arenas`` or a snapshot resizes it).
    obj_size_built = 0.2

    def __init__(self, num_arenas: int, num_objects: int = 3, config: PhysicsConfig | None = None) -> None:
        if num_arenas < 1 or num_objects < 1:
            raise ValueError(f"need num_arenas >= 1 and num_objects >= 1, got {num_arenas}, {num_objects}")
        self._init_arrays(num_arenas, num_objects, config if config is not None else PhysicsConfig())
        self._build_blocks()
        k = num_objects
        default_pos = np.stack([np.linspace(-0.7, 0.7, k), np.full(k, 0.7)], axis=-1)
        self.reset_arenas(
            np.arange(num_arenas),
            np.broadcast_to(default_pos, (num_arenas, k, 2)),
            self.obj_size.copy(),
            self.obj_kind.copy(),
        )

    def _init_arrays(self, num_arenas: int, num_objects: int, config: PhysicsConfig) -> None:
        n, k = num_arenas, num_objects
        self.config = config
        self.num_arenas, self.num_objects = n, k
        self.origins = arena_origins(n, config)
        self.agent_pos = np.zeros((n, 2))
        self.gripper_closed = np.zeros(n, dtype=bool)
        self.obj_pos = np.zeros((n, k, 2))
        self.obj_size = np.full((n, k), self.obj_size_built)
        self.obj_kind = np.full((n, k), int(Kind.FURNITURE), dtype=np.int64)
        self.held = np.full(n, -1, dtype=np.int64)
        self._feeds = np.zeros((n, k, k), dtype=bool)  # [i, a, b]: object b, when touching, makes object a grow
        self._blocks: list[SpaceBlock] = []
        self._revision_floor = 0
        self._pool: ThreadPoolExecutor | None = None
        self._workers = 1

    # ------------------------------------------------------------------------------------------------ building
    def _build_blocks(self) -> None:
        """(Re)build every block's Space in the canonical order, bind the poses, read the state, size the pool."""
        cfg, n = self.config, self.num_arenas
        if cfg.arena_origin_offset != 0:
            check_one_binade(self.origins, cfg)
        floor = self.space_revision + 1  # above every revision so far: readers see the rebuild
        per = cfg.arenas_per_space
        self._blocks = [SpaceBlock(self, lo, min(lo + per, n), floor) for lo in range(0, n, per)]
        self._revision_floor = floor
        self._pose = np.zeros((sum(block.num_rows for block in self._blocks), 3))
        self._pose_view = self._pose.view()
        self._pose_view.setflags(write=False)
        self._row_offsets = np.cumsum([0] + [block.num_rows for block in self._blocks])
        for block, lo in zip(self._blocks, self._row_offsets[:-1], strict=True):
            block.bind_poses(self._pose[lo : lo + block.num_rows])
        self._size_pool()

    def _size_pool(self) -> None:
        """:func:`worker_threads` threads step the blocks: the calling thread and a pool of the others (none for 1)."""
        workers = worker_threads(self.config, len(self._blocks))
        if workers == self._workers and (self._pool is not None) == (workers > 1):
            return
        if self._pool is not None:
            self._pool.shutdown(wait=True)
        self._pool = ThreadPoolExecutor(workers - 1, thread_name_prefix="physics-block") if workers > 1 else None
        self._workers = workers

    def close(self) -> None:
        """Stop the worker threads (if any); the simulation still steps afterwards, in the calling thread."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
        self._pool, self._workers = None, 1

    @property
    def contact_margin(self) -> float:
        """Extra distance of the contact rule: the config's ``contact_margin``."""
        return self.config.contact_margin

    @property
    def step_duration(self) -> float:
        """Simulated seconds per env step: the config's ``step_duration``."""
        return self.config.step_duration

    @property
    def arena_half_width(self) -> float:
        """Half-width of each arena's square: the config's ``arena_half_width``."""
        return self.config.arena_half_width

    # ------------------------------------------------------------------------------------------------ blocks
    @property
    def blocks(self) -> tuple[SpaceBlock, ...]:
        """The blocks, in arena order: block ``b`` holds arenas ``b · arenas_per_space`` onwards."""
        return tuple(self._blocks)

    @property
    def threads(self) -> int:
        """Threads stepping the blocks now, the calling thread included (1: it alone, no pool)."""
        return self._workers

    def block_of(self, arena: int) -> SpaceBlock:
        """The block holding ``arena``."""
        if not 0 <= arena < self.num_arenas:
            raise IndexError(f"arena {arena} out of range for {self.num_arenas} arenas")
        return self._blocks[arena // self.config.arenas_per_space]

    def _local(self, arena: int) -> tuple[SpaceBlock, int]:
        block = self.block_of(arena)
        return block, arena - block.start

    @property
    def spaces(self) -> tuple[pymunk.Space, ...]:
        """Every block's pymunk Space, in arena order."""
        return tuple(block.space for block in self._blocks)

    @property
    def space(self) -> pymunk.Space:
        """The pymunk Space, for a simulation that has one (N <= ``arenas_per_space``); else see :attr:`spaces`
        and :meth:`arena_space`."""
        if len(self._blocks) != 1:
            raise ValueError(
                f"{self.num_arenas} arenas are in {len(self._blocks)} Spaces of at most "
                f"{self.config.arenas_per_space} arenas: use `spaces`, or `arena_space(i)` for arena i's"
            )
        return self._blocks[0].space

    def arena_space(self, arena: int) -> ArenaSpace:
        """The Space holding ``arena``, with its body poses (what a debug draw of that arena reads)."""
        return ArenaSpace(self, arena)

    def agent_body(self, arena: int) -> pymunk.Body:
        """The agent's pymunk body in ``arena`` (world frame; replaced when a snapshot rebuilds the Space)."""
        block, i = self._local(arena)
        return block._agents[i]

    def control_body(self, arena: int) -> pymunk.Body:
        """The kinematic control body that drags ``arena``'s agent (Chipmunk's "tank" pattern)."""
        block, i = self._local(arena)
        return block._controls[i]

    def object_body(self, arena: int, k: int) -> pymunk.Body:
        """The pymunk body of object ``k`` of ``arena``."""
        block, i = self._local(arena)
        return block._obj_bodies[i][k]

    def object_shape(self, arena: int, k: int) -> pymunk.Circle:
        """The circle of object ``k`` of ``arena`` (its radius is half the object's size)."""
        block, i = self._local(arena)
        return block._obj_shapes[i][k]

    def grasp_joint(self, arena: int) -> pymunk.PivotJoint | None:
        """The joint holding ``arena``'s held object, ``None`` when nothing is held."""
        block, i = self._local(arena)
        return block._grasp[i]

    def grasp_joints(self) -> list[pymunk.PivotJoint | None]:
        """Every arena's grasp joint (:meth:`grasp_joint`), in arena order."""
        return [joint for block in self._blocks for joint in block._grasp]

    def _resize(self, arena: int, k: int, size: float) -> None:
        """Resize object ``k`` of ``arena``'s circle (and mass) to ``size``, leaving ``obj_size`` as it is."""
        block, i = self._local(arena)
        block._resize(i, k, size)

    # ------------------------------------------------------------------------------------------------ body poses
    @property
    def space_revision(self) -> int:
        """Changes whenever some Space's shapes or constraints change (a resize, a grasp, a release) or the Spaces
        are rebuilt: a reader of the Spaces (a debug draw) re-reads their geometry only then. Body poses change
        every step."""
        floor = self._revision_floor
        return floor + sum(block.revision - floor for block in self._blocks)

    @property
    def body_poses(self) -> np.ndarray:
        """(B, 3) ``[angle, x, y]`` (world frame) of every body of every Space, block after block, each block's
        rows in ``pymunk.batch``'s order (see :meth:`body_row`), as read after the last step, reset or restore.
        Read-only; the array is updated in place, so copy what you keep. What a debug draw needs, at no cost: the
        step reads it anyway."""
        return self._pose_view

    def body_row(self, body: pymunk.Body) -> int:
        """The row of ``body`` in :attr:`body_poses` (KeyError for a body this simulation does not hold)."""
        for block, offset in zip(self._blocks, self._row_offsets[:-1], strict=True):
            row = block._row_of_body_id.get(body.id)
            if row is not None:
                return int(offset) + row
        raise KeyError(body)

    # ------------------------------------------------------------------------------------------------ Backend
    def reset_arenas(self, ids: np.ndarray, obj_pos: np.ndarray, obj_size: np.ndarray, obj_kind: np.ndarray) -> None:
        """Start arenas ``ids`` (M,) afresh: agent at rest at (0, 0), gripper open, nothing held, objects at rest at
        ``obj_pos`` (M, K, 2, arena frame) with diameters ``obj_size`` (M, K) and kinds ``obj_kind`` (M, K).
        Other arenas are untouched."""
        ids = np.asarray(ids, dtype=np.intp).reshape(-1)
        m, k = len(ids), self.num_objects
        obj_pos = np.asarray(obj_pos, dtype=np.float64)
        obj_size = np.asarray(obj_size, dtype=np.float64)
        obj_kind = np.asarray(obj_kind, dtype=np.int64)
        if obj_pos.shape != (m, k, 2) or obj_size.shape != (m, k) or obj_kind.shape != (m, k):
            raise ValueError(
                f"reset_arenas for {m} arenas needs obj_pos ({m}, {k}, 2), obj_size ({m}, {k}), obj_kind ({m}, {k}); "
                f"got {obj_pos.shape}, {obj_size.shape}, {obj_kind.shape}"
            )
        if m == 0:
            return
        if len(np.unique(ids)) != m or ids.min() < 0 or ids.max() >= self.num_arenas:
            raise ValueError(f"arena ids must be distinct and in [0, {self.num_arenas}), got {ids}")
        if not (np.isfinite(obj_pos).all() and (obj_size > 0).all()):
            raise ValueError("object positions must be finite and sizes positive")
        if obj_kind.min() < 0 or obj_kind.max() >= len(Kind):
            raise ValueError(f"object kinds must be Kind codes in [0, {len(Kind)}), got {obj_kind}")
        which = ids // self.config.arenas_per_space
        if len(self._blocks) == 1:
            self._blocks[0].reset(ids, obj_pos, obj_size, obj_kind)
            return
        for b in np.unique(which):
            sel = np.flatnonzero(which == b)
            block = self._blocks[int(b)]
            block.reset(ids[sel] - block.start, obj_pos[sel], obj_size[sel], obj_kind[sel])

    def step(self, actions: np.ndarray) -> None:
        """Advance every arena one env step. ``actions`` (N, 3) are finite and in [-1, 1] (checked upstream):
        ``a[0:2]`` commands a displacement of ``move_scale · a[0:2]``, the gripper is closed iff ``a[2] > 0``.
        With a pool, the blocks are stepped in parallel (the results are the same)."""
        actions = np.asarray(actions, dtype=np.float64)
        assert actions.shape == (self.num_arenas, 3), f"actions must be ({self.num_arenas}, 3), got {actions.shape}"
        blocks = self._blocks
        if self._pool is None:
            for block in blocks:
                block.step(actions[block.start : block.stop])
            return
        # The calling thread and the pool's threads take the next block not yet taken until none is left: one task
        # per thread rather than per block (fewer hand-offs), and a thread that finishes early takes more.
        taken, lock = [0], threading.Lock()

        def take_blocks() -> None:
            while True:
                with lock:
                    j = taken[0]
                    taken[0] = j + 1
                if j >= len(blocks):
                    return
                blocks[j].step(actions[blocks[j].start : blocks[j].stop])

        helpers = [self._pool.submit(take_blocks) for _ in range(self._workers - 1)]
        try:
            take_blocks()
        finally:
            wait(helpers)  # every block is stepped before this returns or raises
        for helper in helpers:
            helper.result()  # re-raises a helper's exception

    def object_contacts(self) -> np.ndarray:
        """(N, K, K) bool, symmetric, False on the diagonal: object pairs touching by the contact rule."""
        return contact_matrix(self.obj_pos, self.obj_size, self.config.contact_margin)

    def agent_contacts(self) -> np.ndarray:
        """(N, K) bool: objects the agent touches by the contact rule."""
        return agent_touching(self.agent_pos, self.obj_pos, self.obj_size, self.config)[0]

    # ------------------------------------------------------------------------------------------------ snapshots
    def snapshot(self) -> bytes:
        """The whole simulation as bytes (numpy arrays and the config), to :meth:`restore` or :meth:`from_snapshot`.

        Chipmunk's warm-start caches (accumulated contact and joint impulses) are not kept, so a restored copy would
        drift from the original by solver-tolerance amounts. To make "restore, then continue" bit-identical to
        continuing the original, this simulation rebuilds itself from the snapshot before returning: it and every
        copy restored from the bytes then follow the same trajectory. Taking a snapshot is therefore an event of the
        run (a run with a snapshot differs, slightly, from one without), and references to the old Spaces and their
        bodies become stale (the public arrays stay valid). Takes ~40 ms of CPU and 80 KB at N = 256.
        """
        state = self._capture()
        self._load(state)
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    def restore(self, data: bytes) -> None:
        """Load a :meth:`snapshot` of a simulation with the same N and K, writing the public arrays in place. The
        snapshot's config comes with it (``arenas_per_space`` and ``threads`` included)."""
        state = self._unpickle(data)
        if (state["num_arenas"], state["num_objects"]) != (self.num_arenas, self.num_objects):
            raise ValueError(
                f"snapshot has N={state['num_arenas']}, K={state['num_objects']}; "
                f"this sim has N={self.num_arenas}, K={self.num_objects}"
            )
        self._load(state)

    @classmethod
    def from_snapshot(cls, data: bytes) -> PhysicsSim:
        """A new simulation from a :meth:`snapshot`."""
        sim = cls.__new__(cls)
        sim.__setstate__(cls._unpickle(data))
        return sim

    def __getstate__(self) -> dict[str, Any]:
        """Pickling (and ``copy.deepcopy``) stores what :meth:`snapshot` stores and, like it, rebuilds this
        simulation, so that it and its copy continue the identical trajectory."""
        state = self._capture()
        self._load(state)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Rebuild from the state of :meth:`__getstate__` (or an unpickled :meth:`snapshot`)."""
        if not isinstance(state, dict) or state.get("version") != _SNAPSHOT_VERSION:
            raise ValueError("not a PhysicsSim snapshot of this version")
        self._init_arrays(state["num_arenas"], state["num_objects"], state["config"])
        self._load(state)

    @staticmethod
    def _unpickle(data: bytes) -> dict[str, Any]:
        state = pickle.loads(data)
        if not isinstance(state, dict) or state.get("version") != _SNAPSHOT_VERSION:
            raise ValueError("not a PhysicsSim snapshot of this version")
        return state

    def _capture(self) -> dict[str, Any]:
        """Copies of everything the simulation is made of, per arena and in arena coordinates (the same whatever
        the blocks are)."""
        parts = [block.capture() for block in self._blocks]
        return {
            "version": _SNAPSHOT_VERSION,
            "config": self.config,
            "num_arenas": self.num_arenas,
            "num_objects": self.num_objects,
            "bodies": np.concatenate([p["bodies"] for p in parts]),  # (N, 2 + K, 4): x, y, vx, vy
            "angular": np.concatenate([p["angular"] for p in parts]),  # (N, 2 + K, 2): angle, angular velocity
            "grasp_anchor": np.concatenate([p["grasp_anchor"] for p in parts]),
            "gripper_closed": self.gripper_closed.copy(),
            "obj_size": self.obj_size.copy(),
            "obj_kind": self.obj_kind.copy(),
            "held": self.held.copy(),
        }

    def _load(self, state: dict[str, Any]) -> None:
        """Rebuild the Spaces in the canonical order and set every body, size and grasp from ``state``."""
        self.config = state["config"]
        self.origins = arena_origins(self.num_arenas, self.config)
        self._build_blocks()
        for block in self._blocks:
            block.load(state)
