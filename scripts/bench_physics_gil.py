"""How much of a physics env step runs with the GIL released: the bound on what threads can win.

``PhysicsConfig.threads`` steps the blocks of Spaces in parallel threads. Only Chipmunk's solver (``Space.step``,
called through cffi, which releases the GIL) can overlap; the rest of a block's step (releases, control bodies,
reading the state, grasps, growth) holds the GIL. This script times ``Space.step`` inside each env step on one
thread and prints its share p of the step and Amdahl's bound 1 / ((1 - p) + p / T) on T threads, next to the cost
per arena-step. The share is a ratio within one process, so a busy machine moves it less than it moves speeds.

    python scripts/bench_physics_gil.py --sizes 1024,4096 --arenas-per-space 128,2048 --json /tmp/gil.json

docs/physics.md (Many arenas, in blocks of Spaces) compares the bound with the measured thread speed-ups.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pymunk
from rich.console import Console
from rich.table import Table

from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.physics_invariants import random_actions, random_scenes
from imagine_phys.envs.physics_sim import PhysicsSim
from imagine_phys.experiments.machine import provenance


def measure(num_arenas: int, arenas_per_space: int, steps: int, seed: int = 0) -> dict[str, Any]:
    """One thread, ``steps`` env steps after 5 warm-up steps: the cost per arena-step and ``Space.step``'s share."""
    sim = PhysicsSim(num_arenas, 3, PhysicsConfig(arenas_per_space=arenas_per_space, threads=1))
    rng = np.random.default_rng(seed)
    sim.reset_arenas(np.arange(num_arenas), *random_scenes(rng, num_arenas))
    actions = np.zeros((num_arenas, 3))
    in_solver = [0.0]
    original = pymunk.Space.step

    def timed(space: pymunk.Space, dt: float) -> None:
        start = time.perf_counter()
        original(space, dt)
        in_solver[0] += time.perf_counter() - start

    pymunk.Space.step = timed  # type: ignore[method-assign,assignment]
    try:
        for _ in range(5):
            actions = random_actions(rng, actions, 0.1)
            sim.step(actions)
        in_solver[0] = 0.0
        start = time.perf_counter()
        for _ in range(steps):
            actions = random_actions(rng, actions, 0.1)
            sim.step(actions)
        total = time.perf_counter() - start
    finally:
        pymunk.Space.step = original  # type: ignore[method-assign]
        sim.close()
    share = in_solver[0] / total
    return {"num_arenas": num_arenas, "arenas_per_space": arenas_per_space, "steps": steps,
            "us_per_arena_step": total / steps / num_arenas * 1e6, "solver_share": share,
            "amdahl_2_threads": 1.0 / ((1.0 - share) + share / 2.0)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="1024,4096", help="comma-separated numbers of arenas")
    parser.add_argument("--arenas-per-space", default="128,2048", help="comma-separated block sizes")
    parser.add_argument("--steps", type=int, default=30, help="timed env steps per row")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args(argv)
    rows = [measure(n, b, args.steps) for n in (int(s) for s in args.sizes.split(","))
            for b in (int(s) for s in args.arenas_per_space.split(","))]
    table = Table(title="Space.step's share of a physics env step (one thread)")
    for column in ("N", "arenas per Space", "µs per arena-step", "Space.step share", "Amdahl bound, 2 threads"):
        table.add_column(column, justify="right")
    for r in rows:
        table.add_row(str(r["num_arenas"]), str(r["arenas_per_space"]), f"{r['us_per_arena_step']:.1f}",
                      f"{r['solver_share']:.2f}", f"{r['amdahl_2_threads']:.2f}×")
    Console().print(table)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        record = {**provenance("bench_physics_gil", argv if argv is not None else sys.argv[1:]), "rows": rows}
        args.json.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
