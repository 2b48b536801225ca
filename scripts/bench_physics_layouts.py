"""Measure the design alternatives of the physics backend and the speed of the chosen one.

Sections (``--sections``; each prints a table and fills its key of docs/results/bench_physics_layouts.json):

- ``layouts``: layout × state I/O, physics + I/O only (no gripper or growth logic), random actions: one Space
  holding all arenas vs one Space per arena; ``pymunk.batch`` vs Python attribute reads/writes. (The chosen layout
  since cuts N > ``arenas_per_space`` into blocks of Spaces: ``scripts/bench_envs.py --threads``.)
- ``drive_and_growth_detection``: the agent drive — infinite-moment disc + PivotJoint (chosen) vs finite moment +
  PivotJoint + GearJoint (the tank demo) — and growth detection: the numpy contact rule (chosen) vs adding
  ``Space.on_collision`` begin/separate callbacks that keep a supply–living contact set (their cost only).
- ``substeps_sweep``: substeps × solver iterations, speed at N = 256 and worst overlaps over a random-action run.
- ``chosen``: the chosen configuration, full ``PhysicsSim.step`` (I/O, gripper, growth) at N = 1, 64, 256, 1024.

Timings are env-steps per second of this process's CPU time over a whole random-action sequence (persistent
random actions, random gripper), best of ``--repeats`` interleaved passes: the machine may be shared by other jobs.
Wall-clock figures of the headline and the load averages are recorded too. A partial run updates only its keys.

    python scripts/bench_physics_layouts.py                      # everything, ~5 minutes
    python scripts/bench_physics_layouts.py --sections chosen    # the headline only
    python scripts/bench_physics_layouts.py --quick              # smaller, for a smoke test
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pymunk
import pymunk.batch as pb

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from imagine_phys.envs import physics_invariants  # noqa: E402
from imagine_phys.envs.physics_config import PhysicsConfig  # noqa: E402
from imagine_phys.envs.physics_sim import PhysicsSim  # noqa: E402
from imagine_phys.scene.kinds import IS_SUPPLY  # noqa: E402

StepFn = Callable[[np.ndarray], None]
ActionsFor = Callable[[int], np.ndarray]


def action_sequence(rng: np.random.Generator, steps: int, n: int) -> np.ndarray:
    """(steps, n, 3) random actions with persistence (as in the invariant check)."""
    out = np.empty((steps, n, 3))
    a = np.zeros((n, 3))
    for t in range(steps):
        a = physics_invariants.random_actions(rng, a, 0.25)
        out[t] = a
    return out


def one_space(cfg: PhysicsConfig, n: int) -> PhysicsConfig:
    """``cfg`` with all ``n`` arenas in one Space (the layouts compared here are of one Space)."""
    return replace(cfg, arenas_per_space=max(n, cfg.arenas_per_space))


def scene_sim(n: int, cfg: PhysicsConfig, seed: int = 0) -> PhysicsSim:
    rng = np.random.default_rng(seed)
    sim = PhysicsSim(n, 3, cfg)
    sim.reset_arenas(np.arange(n), *physics_invariants.random_scenes(rng, n))
    return sim


def compare(
    variants: dict[str, StepFn], actions: np.ndarray, repeats: int, clock: Callable[[], float] | None = None
) -> dict[str, float]:
    """Env-steps/s of each variant over the whole of ``actions``: the best of ``repeats`` passes.

    The machine may be shared (2 vCPUs, other jobs), so the variants are interleaved — one pass of each per round,
    in a rotating order — and each keeps its best round: all of them get the same chances of a quiet machine.
    Passes are timed with this process's CPU time (``time.process_time``, which does not count waiting for a CPU)
    unless ``clock`` says otherwise. Every pass covers the whole random-action sequence (an average over states)."""
    clock = clock if clock is not None else time.process_time
    names = list(variants)
    for name in names:
        variants[name](actions[0])
    best = dict.fromkeys(names, np.inf)
    for r in range(repeats):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            step = variants[name]
            t0 = clock()
            for a in actions:
                step(a)
            best[name] = min(best[name], clock() - t0)
    return {name: actions.shape[0] * actions.shape[1] / t for name, t in best.items()}


# ---------------------------------------------------------------------------------------------- 1. layouts
def one_space_batch(n: int, cfg: PhysicsConfig) -> StepFn:
    block = scene_sim(n, one_space(cfg, n)).blocks[0]  # the engine of one Space, driven directly
    speed, dt = cfg.agent_speed, cfg.substep_duration

    def step(a: np.ndarray) -> None:
        io = block._io
        io[block._row_ctrl, :2] = io[block._row_agent, :2]
        io[block._row_ctrl, 2:] = a[:, :2] * speed
        pb.set_space_bodies(block.space, pb.BodyFields.POSITION | pb.BodyFields.VELOCITY, block._set_buf)
        for _ in range(cfg.substeps):
            block.space.step(dt)
        block._read_state()

    return step


def _python_io_step(sims: list[tuple[PhysicsSim, int]], cfg: PhysicsConfig) -> StepFn:
    """Per-arena Python attribute I/O over (sim, arena) pairs; one space.step loop per distinct Space."""
    spaces = list({id(space): space for s, _ in sims for space in s.spaces}.values())
    speed, dt = cfg.agent_speed, cfg.substep_duration
    n = len(sims)
    agent_pos, obj_pos = np.zeros((n, 2)), np.zeros((n, 3, 2))
    controls = [sim.control_body(i) for sim, i in sims]
    agents = [sim.agent_body(i) for sim, i in sims]
    objects = [[sim.object_body(i, k) for k in range(sim.num_objects)] for sim, i in sims]

    def step(a: np.ndarray) -> None:
        for row in range(n):
            controls[row].position = agents[row].position
            controls[row].velocity = (a[row, 0] * speed, a[row, 1] * speed)
        for space in spaces:
            for _ in range(cfg.substeps):
                space.step(dt)
        for row, (sim, i) in enumerate(sims):
            ox, oy = sim.origins[i]
            x, y = agents[row].position
            agent_pos[row] = x - ox, y - oy
            for k, body in enumerate(objects[row]):
                x, y = body.position
                obj_pos[row, k] = x - ox, y - oy

    return step


def one_space_python(n: int, cfg: PhysicsConfig) -> StepFn:
    sim = scene_sim(n, one_space(cfg, n))
    return _python_io_step([(sim, i) for i in range(n)], cfg)


def per_arena_python(n: int, cfg: PhysicsConfig) -> StepFn:
    return _python_io_step([(scene_sim(1, cfg, seed=i), 0) for i in range(n)], cfg)


def per_arena_batch(n: int, cfg: PhysicsConfig) -> StepFn:
    steps = [one_space_batch(1, cfg) for _ in range(n)]

    def step(a: np.ndarray) -> None:
        for i, s in enumerate(steps):
            s(a[i : i + 1])

    return step


LAYOUTS: dict[str, Callable[[int, PhysicsConfig], StepFn]] = {
    "one Space, pymunk.batch I/O": one_space_batch,
    "one Space, Python attribute I/O": one_space_python,
    "Space per arena, pymunk.batch I/O": per_arena_batch,
    "Space per arena, Python attribute I/O": per_arena_python,
}


def stepping_with_resets(n: int, cfg: PhysicsConfig, episode: int = 50) -> StepFn:
    """Full steps, with every arena reset to a fresh random scene every ``episode`` steps."""
    rng = np.random.default_rng(1)
    sim = scene_sim(n, cfg)
    scenes = [physics_invariants.random_scenes(rng, n) for _ in range(4)]
    ids = np.arange(n)
    count = [0]

    def step(a: np.ndarray) -> None:
        sim.step(a)
        count[0] += 1
        if count[0] % episode == 0:
            sim.reset_arenas(ids, *scenes[(count[0] // episode) % len(scenes)])

    return step


# ---------------------------------------------------------------------------------------------- 2. drive
def gear_drive_sim(n: int, cfg: PhysicsConfig) -> PhysicsSim:
    """A PhysicsSim whose agents have a finite moment and a GearJoint to the control body (the tank demo)."""
    sim = scene_sim(n, cfg)
    for i in range(n):
        control, agent = sim.control_body(i), sim.agent_body(i)
        agent.moment = pymunk.moment_for_circle(cfg.agent_mass, 0.0, cfg.agent_size / 2)
        gear = pymunk.GearJoint(control, agent, 0.0, 1.0)
        gear.max_bias, gear.max_force = 0.0, 10.0
        sim.block_of(i).space.add(gear)
    return sim


# ---------------------------------------------------------------------------------------------- 3. growth
SUPPLY_TYPE, LIVING_TYPE, OTHER_TYPE = 1, 2, 3


def _begin(arbiter: pymunk.Arbiter, space: pymunk.Space, data: dict) -> None:
    a, b = arbiter.shapes
    data["touching"].add((id(a), id(b)))


def _separate(arbiter: pymunk.Arbiter, space: pymunk.Space, data: dict) -> None:
    a, b = arbiter.shapes
    data["touching"].discard((id(a), id(b)))


def on_collision_sim(n: int, cfg: PhysicsConfig) -> tuple[PhysicsSim, dict]:
    sim = scene_sim(n, cfg)
    for i in range(n):
        for k in range(sim.num_objects):
            shape, kind = sim.object_shape(i, k), sim.obj_kind[i, k]
            shape.collision_type = SUPPLY_TYPE if IS_SUPPLY[kind] else (LIVING_TYPE if kind <= 1 else OTHER_TYPE)
    data: dict = {"touching": set()}
    for space in sim.spaces:
        space.on_collision(SUPPLY_TYPE, LIVING_TYPE, begin=_begin, separate=_separate, data=data)
    return sim, data


# ---------------------------------------------------------------------------------------------- main
def _cell(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.0f}" if abs(value) >= 100 else f"{value:.4f}"
    return str(value)


def table(title: str, header: tuple[str, ...], rows: list[tuple]) -> None:
    cells = [[_cell(c) for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(header)]
    print(f"\n## {title}")
    for row in [list(header), *cells]:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)))


def section_layouts(cfg: PhysicsConfig, actions_for: ActionsFor, repeats: int, quick: bool) -> list[dict]:
    rows, out = [], []
    chosen = "one Space, pymunk.batch I/O"
    for n in (1, 64, 256) if quick else (1, 64, 256, 1024):
        rates = compare({name: make(n, cfg) for name, make in LAYOUTS.items()}, actions_for(n), repeats)
        for name, rate in rates.items():
            rows.append((n, name, rate, rate / rates[chosen]))
            out.append({"num_arenas": n, "layout": name, "env_steps_per_s": rate})
    table("1. layout x state I/O (physics + I/O only), env-steps/s", ("N", "layout", "env-steps/s", "vs chosen"), rows)
    return out


def section_drive_and_growth(cfg: PhysicsConfig, actions_for: ActionsFor, repeats: int, quick: bool) -> dict:
    n = 256
    base = scene_sim(n, cfg)
    rates = compare(
        {
            "infinite moment + PivotJoint (chosen)": base.step,
            "finite moment + PivotJoint + GearJoint": gear_drive_sim(n, cfg).step,
            "chosen + on_collision begin/separate contact set": on_collision_sim(n, cfg)[0].step,
        },
        actions_for(n),
        repeats,
    )
    table("2-3. agent drive and growth detection at N=256 (full step)", ("variant", "env-steps/s"), list(rates.items()))
    contacts_us = _time_call(base.object_contacts, 200) * 1e6
    print(f"object_contacts() (the numpy contact rule used for growth), all 256 arenas: {contacts_us:.1f} µs")
    return {"env_steps_per_s": rates, "object_contacts_us_n256": contacts_us}


def section_substeps(cfg: PhysicsConfig, actions_for: ActionsFor, repeats: int, quick: bool) -> list[dict]:
    n, invariant_steps = 256, 10_000 if quick else 50_000
    grid = ((5, 5), (8, 5), (10, 5)) if quick else ((4, 5), (5, 5), (5, 10), (6, 5), (7, 5), (8, 5), (8, 10), (10, 5))
    configs = {key: replace(cfg, substeps=key[0], solver_iterations=key[1]) for key in grid}
    rates = compare({key: scene_sim(n, c).step for key, c in configs.items()}, actions_for(n), repeats)
    rows, out = [], []
    for (substeps, iterations), c in configs.items():
        figures = physics_invariants.run(invariant_steps, n, config=c)
        worst = figures["max_penetration_by_pair"]
        rate = rates[(substeps, iterations)]
        rows.append((substeps, iterations, rate, max(worst.values()), worst["agent_wall"], figures["max_abs_pos"]))
        out.append(
            {
                "substeps": substeps,
                "solver_iterations": iterations,
                "env_steps_per_s": rate,
                "invariant_env_steps": figures["env_steps"],
                "max_penetration": max(worst.values()),
                "penetration_by_pair": worst,
                "max_abs_pos": figures["max_abs_pos"],
            }
        )
    table(
        "4. substeps x solver iterations at N=256 (speed; worst overlaps over a random-action run)",
        ("substeps", "iters", "env-steps/s", "max overlap", "agent-wall", "max |pos|"),
        rows,
    )
    return out


def section_chosen(cfg: PhysicsConfig, actions_for: ActionsFor, repeats: int, quick: bool) -> list[dict]:
    rows, out = [], []
    for n in (1, 64, 256, 1024):
        acts = actions_for(n)
        cpu = compare({"step": scene_sim(n, cfg).step, "with_resets": stepping_with_resets(n, cfg)}, acts, repeats)
        wall = compare({"step": scene_sim(n, cfg).step}, acts, repeats, clock=time.perf_counter)
        rows.append((n, cpu["step"], 1e6 / cpu["step"], wall["step"], cpu["with_resets"]))
        out.append(
            {
                "num_arenas": n,
                "env_steps_per_s": cpu["step"],
                "us_per_env_step": 1e6 / cpu["step"],
                "env_steps_per_s_wall_clock": wall["step"],
                "env_steps_per_s_with_resets_every_50": cpu["with_resets"],
            }
        )
    table(
        "5. PhysicsSim.step, chosen config (full step incl. I/O, gripper, growth)",
        ("N", "env-steps/s", "µs per env-step", "wall-clock env-steps/s", "incl. resets of all arenas every 50"),
        rows,
    )
    return out


SECTIONS = {
    "layouts": section_layouts,
    "drive_and_growth_detection": section_drive_and_growth,
    "substeps_sweep": section_substeps,
    "chosen": section_chosen,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and sizes (smoke test)")
    parser.add_argument("--repeats", type=int, default=5, help="passes over the action sequence per timing")
    parser.add_argument("--sections", default=",".join(SECTIONS), help=f"comma-separated subset of {list(SECTIONS)}")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "bench_physics_layouts.json")
    args = parser.parse_args(argv)
    cfg = PhysicsConfig()
    rng = np.random.default_rng(0)
    env_steps = 20_000 if args.quick else 100_000

    def actions_for(n: int) -> np.ndarray:
        return action_sequence(rng, int(np.clip(env_steps // n, 200, 5000)), n)

    # a partial run updates its sections of an existing result file
    results: dict = json.loads(args.out.read_text()) if args.out.exists() else {}
    results["config"] = asdict(cfg)
    machine = {"python": platform.python_version(), "pymunk": pymunk.version, "cpus": os.cpu_count()}
    for name in args.sections.split(","):
        load_before = os.getloadavg()
        results[name] = SECTIONS[name](cfg, actions_for, args.repeats, args.quick)
        results.setdefault("machine", {})[name] = {
            **machine,
            "load_average_before": load_before,
            "load_average_after": os.getloadavg(),
        }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"\nwrote {args.out}")
    return 0


def _time_call(fn: Callable[[], object], reps: int) -> float:
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t0) / reps)
    return float(best)


if __name__ == "__main__":
    raise SystemExit(main())
