"""Threads or processes: what stops two threads from stepping physics blocks at twice the rate of one.

``PhysicsConfig.threads = 2`` steps the blocks of Spaces in two threads of one process, and gained nothing with
blocks of 128 arenas (docs/physics.md, Many arenas, in blocks of Spaces). Two causes would look alike: the GIL
(hand-offs between the threads' Python parts) or the machine (two vCPUs that do not give twice the work). This
script tells them apart by running the same work four ways, each in fresh child processes started together:

- ``solver``: only ``Space.step`` on a block's Spaces, in a loop (C code, the GIL released throughout);
- ``env``: whole env steps (``PhysicsSim.step``: state I/O, substeps, grasps, growth);

each on one thread, on two threads of one process, and in two processes with half the arenas each. The rate is
arena-steps per second of wall time over all workers, and the speed-up is against one thread of the same work.
Two processes never share a GIL, so if they reach ~2× where two threads do not, the GIL is the cause.

    python scripts/bench_physics_parallel.py --sizes 1024 --arenas-per-space 128,1024 --json /tmp/parallel.json

Run it on a quiet machine: the workers compete with whatever else runs.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import threading
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.physics_invariants import random_actions, random_scenes
from imagine_phys.envs.physics_sim import PhysicsSim
from imagine_phys.experiments.machine import provenance

WORKS = ("solver", "env")
LAYOUTS = ("1 thread", "2 threads", "2 processes")


def _worker(conn: Connection, barrier: Any, work: str, num_arenas: int, arenas_per_space: int, threads: int,
            steps: int, seed: int) -> None:
    """Build a simulation, warm it up, wait at ``barrier``, time ``steps`` steps, and send (start, stop)."""
    sim = PhysicsSim(num_arenas, 3, PhysicsConfig(arenas_per_space=arenas_per_space, threads=threads))
    rng = np.random.default_rng(seed)
    sim.reset_arenas(np.arange(num_arenas), *random_scenes(rng, num_arenas))
    actions = np.zeros((num_arenas, 3))
    for _ in range(5):  # moving agents, so the solver has contacts to resolve
        actions = random_actions(rng, actions, 0.1)
        sim.step(actions)
    plan = [random_actions(rng, actions, 0.1) for _ in range(steps)] if work == "env" else []
    spaces, dt, substeps = sim.spaces, sim.config.substep_duration, sim.config.substeps

    def solve(share: tuple[Any, ...]) -> None:
        for _ in range(steps):
            for space in share:
                for _ in range(substeps):
                    space.step(dt)

    barrier.wait()
    start = time.perf_counter()  # CLOCK_MONOTONIC: comparable across processes
    if work == "env":
        for a in plan:
            sim.step(a)
    elif threads == 1:
        solve(spaces)
    else:
        helper = threading.Thread(target=solve, args=(spaces[1::2],))
        helper.start()
        solve(spaces[0::2])
        helper.join()
    stop = time.perf_counter()
    sim.close()
    conn.send((start, stop))
    conn.close()


def measure(work: str, layout: str, num_arenas: int, arenas_per_space: int, steps: int, seed: int = 0) -> float:
    """Wall-clock µs per arena-step of ``work`` laid out as ``layout`` (one of ``LAYOUTS``), in fresh processes."""
    if work not in WORKS or layout not in LAYOUTS:
        raise ValueError(f"work must be one of {WORKS} and layout one of {LAYOUTS}, got {work!r}, {layout!r}")
    processes, threads = (2, 1) if layout == "2 processes" else (1, 2 if layout == "2 threads" else 1)
    if num_arenas % processes:
        raise ValueError(f"{num_arenas} arenas do not split over {processes} processes")
    # fork where there is one (the workers build their simulations after it); spawn elsewhere
    context = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    barrier = context.Barrier(processes)
    pipes, children = [], []
    for p in range(processes):
        parent_end, child_end = context.Pipe(duplex=False)
        child = context.Process(target=_worker, args=(child_end, barrier, work, num_arenas // processes,
                                                       arenas_per_space, threads, steps, seed + p))
        child.start()
        pipes.append(parent_end)
        children.append(child)
    spans = [pipe.recv() for pipe in pipes]
    for child in children:
        child.join()
        if child.exitcode != 0:
            raise RuntimeError(f"a benchmark worker exited with code {child.exitcode}")
    wall = max(stop for _, stop in spans) - min(start for start, _ in spans)
    return wall / steps / num_arenas * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="1024", help="comma-separated numbers of arenas (even)")
    parser.add_argument("--arenas-per-space", default="128,1024", help="comma-separated block sizes")
    parser.add_argument("--steps", type=int, default=40, help="timed env steps per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="measurements per cell; the fastest is kept")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args(argv)
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        for b in (int(s) for s in args.arenas_per_space.split(",")):
            for work in WORKS:
                cost = {layout: min(measure(work, layout, n, b, args.steps) for _ in range(args.repeats))
                        for layout in LAYOUTS}
                rows.append({"num_arenas": n, "arenas_per_space": b, "work": work,
                             "us_per_arena_step": cost,
                             "speedup": {k: cost["1 thread"] / v for k, v in cost.items()}})
    table = Table(title="Physics blocks on two threads or two processes (speed-up against one thread)")
    for column in ("N", "arenas per Space", "work", "µs per arena-step, 1 thread", "2 threads", "2 processes"):
        table.add_column(column, justify="right")
    for r in rows:
        table.add_row(str(r["num_arenas"]), str(r["arenas_per_space"]), r["work"],
                      f"{r['us_per_arena_step']['1 thread']:.2f}", f"{r['speedup']['2 threads']:.2f}×",
                      f"{r['speedup']['2 processes']:.2f}×")
    Console().print(table)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        record = {**provenance("bench_physics_parallel", argv if argv is not None else sys.argv[1:]), "rows": rows}
        args.json.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
