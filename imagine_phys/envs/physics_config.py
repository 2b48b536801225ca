"""Every physical parameter of the pymunk backend, in one frozen dataclass (docs/physics.md, Parameters).

Units: lengths in arena units (the arena is [-1.2, 1.2]², objects are 0.2–0.34 across, the agent 0.05), time in
simulated seconds, masses in arbitrary units (an object of size 0.25 weighs about as much as the agent).

The defaults were chosen by measurement: ``scripts/bench_physics_layouts.py`` (speed, substeps × solver
iterations), ``scripts/physics_invariants.py`` (overlaps, containment over a million random env-steps) and
``tests/test_physics_sim.py`` (behaviour: the agent covers 0.15 per step at full action, also while pushing or
carrying the heaviest object; pushed objects come to rest; a scripted "go, grasp, carry" controller puts any object
anywhere; a carried supply makes its target grow). Figures are in ``docs/results/``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from imagine_phys.scene.arena import AGENT_SIZE, ARENA_HALF_WIDTH, MOVE_SCALE


@dataclass(frozen=True)
class PhysicsConfig:
    """Physical parameters of :class:`imagine_phys.envs.physics_sim.PhysicsSim`."""

    # --- time -------------------------------------------------------------------------------------------------
    step_duration: float = 0.1
    """Simulated seconds per env step; the agent's commanded speed is ``move_scale / step_duration`` (1.5/s)."""
    substeps: int = 8
    """Fixed number of ``space.step`` calls per env step. Contacts are discrete, so a body can enter another by up
    to one substep of travel (0.15 / substeps per axis at full speed) before the solver pushes it back. At 8 the
    agent's centre stays inside ±1.2 (needs < 0.025 per substep: at least 7) and the worst overlap over 10⁶ random
    env-steps is ≈ 0.038 (an object rammed into a wall; 0.033 with the tree broadphase); 5 substeps overshoot the
    wall (centre at 1.205), 10 halve the speed for ≈ 0.016."""
    solver_iterations: int = 5
    """Chipmunk's solver passes per substep (``Space.iterations``). 5 gave the same overlaps as 10 (measured)."""

    # --- scale (shared with the kinematic backend) --------------------------------------------------------------
    arena_half_width: float = ARENA_HALF_WIDTH
    """Inner faces of the walls are at ±this; agent and objects stay inside."""
    agent_size: float = AGENT_SIZE
    """Diameter of the agent disc."""
    move_scale: float = MOVE_SCALE
    """Commanded displacement per env step at full action: ``move_scale · a[0:2]``."""

    # --- materials and masses ---------------------------------------------------------------------------------
    damping: float = 5e-5
    """``Space.damping``: fraction of its velocity a body keeps after one second; the top-down world's floor
    friction. A body keeps ``5e-5 ** 0.1 ≈ 37%`` of its speed per env step: an object released or pushed at full
    speed slides on about 0.16 (speed / -ln(damping)) and is at rest about 13 steps later."""
    object_density: float = 20.0
    """Mass per unit area of objects: mass = density · π (size/2)²; 0.63 at size 0.2, 0.98 at 0.25, 1.8 at 0.34.
    Re-applied after every growth step so that mass follows the size."""
    agent_mass: float = 1.0
    """Mass of the agent disc. Its moment is infinite: the agent never spins, so a held object keeps its offset."""
    friction: float = 0.3
    """Coulomb friction between touching shapes (agent, objects, walls)."""
    elasticity: float = 0.0
    """Restitution of every shape: 0 = perfectly inelastic, nothing bounces off walls or objects."""

    # --- the agent's drive (Chipmunk's "tank" pattern) ----------------------------------------------------------
    agent_max_force: float = 150.0
    """Max force of the PivotJoint from the kinematic control body to the agent. Holding the heaviest object
    (1.8) at full speed against the damping takes ≈ 42; 150 also accelerates it to full speed within the first
    env step (0.12 instead of 0.13 covered). Finite, so walls and wedged objects stop the agent."""
    agent_max_bias: float = 0.0
    """Max positional-correction speed of the drive joint. 0: it only matches velocities, so the control body is
    never "caught up" with after the agent was blocked (the control body is re-centred on the agent every step)."""

    # --- the gripper --------------------------------------------------------------------------------------------
    grasp_max_force: float = 1500.0
    """Max force of the PivotJoint that pins a held object's centre to the agent (10× the drive: a rigid hold)."""
    contact_margin: float = 0.02
    """Contact rule of this backend: two bodies touch when their centre distance is below the mean of their
    diameters plus this margin (the solver keeps touching shapes a hair apart or slightly overlapping). Used for
    grasping, growth and :meth:`PhysicsSim.object_contacts`."""

    # --- growth -----------------------------------------------------------------------------------------------
    growth_increment: float = 0.04
    """Size added per env step for each touching supply that feeds the object (docs/playground.md, Growth)."""
    max_size: float = 0.34
    """Growth cap on an object's size."""

    # --- collision solver ---------------------------------------------------------------------------------------
    collision_slop: float = 0.002
    """``Space.collision_slop``: overlap the solver tolerates without correcting (Chipmunk's default, 0.1, is
    meant for pixel units). Resting contacts settle at this overlap."""
    overlap_correction: float = 0.3
    """Fraction of an overlap the solver removes per substep (94% per env step at 8 substeps); sets
    ``Space.collision_bias``, which Chipmunk expresses per second. Chipmunk corrects overlaps with separate bias
    velocities, so the correction adds no kinetic energy."""

    # --- layout of the N arenas in their Spaces -------------------------------------------------------------
    wall_thickness: float = 1.0
    """Thickness of the static walls (rounded segments): far above any travel per substep, so nothing tunnels."""
    arena_spacing: float = 8.0
    """Distance between neighbouring arena centres; arenas never touch, so the broadphase never pairs them."""
    arena_columns: int = 32
    """Arenas per row of the grid. Fixed (not derived from N), so arena i has the same origin whatever N is."""
    arena_origin_offset: float = 0.0
    """World coordinate (on both axes) of arena 0's centre; arena i's centre is this plus ``arena_spacing`` times
    its (column, row). 0 keeps arena 0's world frame equal to its arena frame. Adding an origin rounds the low bits
    of a position differently in different arenas, so arena i of N drifts from a lone arena by ~1e-13 per step
    (below 2e-11 after 300 random-action steps, measured). An offset that puts every arena inside one binade, such
    as 1028.0 (every arena in [1024, 2048) for up to 4096 arenas), makes the arithmetic of every arena identical:
    arena i of N is then bit-identical to a lone arena (tested). Must be a multiple of ``arena_spacing / 2``."""
    broadphase: str = "hash"
    """Chipmunk's broadphase: ``"hash"`` (a spatial hash whose cells are ``arena_spacing / 2`` wide, each arena
    covering 2 × 2 of them) or ``"tree"`` (Chipmunk's default bounding-box tree). The solver's result depends on
    the order in which contacts are solved; the tree reports an arena's contact pairs in an order that depends on
    every other arena, so arena i of N departs from a lone arena by ~1e-4 at some contact events and then
    diverges. The hash, built as :class:`~imagine_phys.envs.physics_sim.PhysicsSim` does, reports them in an
    order fixed by that arena alone, at a cost (``scripts/bench_envs.py``)."""

    # --- execution: blocks of arenas, threads ------------------------------------------------------------------
    arenas_per_space: int = 128
    """Arenas per pymunk Space: the N arenas are cut into contiguous blocks of this many (the last may be shorter),
    each in a Space of its own. A Space's cost per arena grows with its size (its hash table, arbiters and bodies
    outgrow the caches), and separate Spaces can be stepped by separate threads. Measured (``PhysicsSim.step``, CPU
    per arena-step, N = 1024, one thread): 9.4 µs at 32 per Space, 8.0 at 64, 7.8 at 128, 8.2 at 256, 9.2 at 512,
    10.3 at 1024 (one Space); at 128 the cost stays flat from N = 256 to 4096 (7.9, 8.0, 8.0 µs; 7.7, 8.2, 8.5 at
    256), and N = 256 already has two Spaces to share between threads (``scripts/bench_envs.py --threads``). Every
    arena keeps its origin whichever block holds it, so with the ``"hash"`` broadphase this changes no result
    (tested bit-identical to one Space); with ``"tree"`` it does (each tree holds only its block)."""
    threads: int = 1
    """Threads stepping the blocks (a thread pool; Chipmunk releases the GIL while it steps a Space), at most one per
    block; 1 steps them one after the other in the calling thread, 0 uses one thread per CPU this process may run
    on. Changes how fast a step runs, never its results (tested bit-identical). Only N > ``arenas_per_space`` has
    several blocks to share out."""

    def __post_init__(self) -> None:
        positive = (
            "step_duration",
            "substeps",
            "solver_iterations",
            "agent_size",
            "agent_mass",
            "object_density",
            "agent_max_force",
            "grasp_max_force",
            "max_size",
            "wall_thickness",
            "arena_spacing",
            "arena_columns",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"PhysicsConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in (
            "agent_max_bias",
            "contact_margin",
            "growth_increment",
            "collision_slop",
            "friction",
            "elasticity",
        ):
            if not getattr(self, name) >= 0:
                raise ValueError(f"PhysicsConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0.0 < self.damping <= 1.0:
            raise ValueError(f"PhysicsConfig.damping must be in (0, 1], got {self.damping!r}")
        if not 0.0 < self.overlap_correction < 1.0:
            raise ValueError(f"PhysicsConfig.overlap_correction must be in (0, 1), got {self.overlap_correction!r}")
        if self.arena_spacing <= self.arena_extent:
            raise ValueError(f"arena_spacing {self.arena_spacing} must exceed an arena's extent {self.arena_extent}")
        for name, low in (("arenas_per_space", 1), ("threads", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
                raise ValueError(f"PhysicsConfig.{name} must be an int >= {low}, got {value!r}")
        if self.broadphase not in ("hash", "tree"):
            raise ValueError(f"PhysicsConfig.broadphase must be 'hash' or 'tree', got {self.broadphase!r}")
        cells = self.arena_origin_offset / self.hash_cell
        if not (math.isfinite(cells) and cells == round(cells)):
            raise ValueError(f"arena_origin_offset {self.arena_origin_offset!r} must be a multiple of {self.hash_cell}")

    @property
    def substep_duration(self) -> float:
        """Seconds per ``space.step``."""
        return self.step_duration / self.substeps

    @property
    def collision_bias(self) -> float:
        """``Space.collision_bias``: fraction of an overlap left after one second of correction."""
        return (1.0 - self.overlap_correction) ** (1.0 / self.substep_duration)

    @property
    def agent_speed(self) -> float:
        """Control-body speed at full action (units per second)."""
        return self.move_scale / self.step_duration

    @property
    def arena_extent(self) -> float:
        """Width of the square an arena's walls occupy (segment ends and caps included)."""
        return 2 * (self.arena_half_width + 1.5 * self.wall_thickness)

    @property
    def hash_cell(self) -> float:
        """Cell size of the spatial-hash broadphase: arena centres sit on cell corners, each arena in 2 × 2 cells."""
        return self.arena_spacing / 2

    def object_mass(self, size: float) -> float:
        """Mass of an object of diameter ``size``."""
        return self.object_density * math.pi * (size / 2) ** 2
