"""Env-steps per second of the Playground: the single env (``gymnasium.make``) and ``make_vec`` at several N.

Every episode lasts 50 steps and starts with a reset organised for a random goal of G_A (autoresets in the vector
env, ``reset(options={"goal": ...})`` in the single env); the final step's descriptions are included. Actions are
uniform random. The repeats of all measurements are interleaved (so that a burst of load on a shared machine hits
every backend alike) and the best of them is kept, both in wall-clock time and in this process's CPU time (which
a busy machine inflates much less). Prints the rows, a side-by-side table (kinematic, physics, their ratio) and
writes JSON (default ``docs/results/bench_envs.json``).

    python scripts/bench_envs.py                                # kinematic rows
    python scripts/bench_envs.py --backends kinematic,physics  # adds physics rows and their ratio to kinematic

Backends: ``kinematic``, ``physics`` (the default ``PhysicsConfig``) and ``physics-tree`` (the same with Chipmunk's
bounding-box broadphase: faster, but arena i of N is no longer arena i alone; see ``PhysicsConfig.broadphase``).
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import imagine_phys  # noqa: F401  (registers the envs)
from grammar.goals import achievable_goals
from imagine_phys.envs.registry import ENVS

ENV_IDS = {entry.backend: entry.id for entry in ENVS}
#: The original kinematic Playground end to end on one core (docs/evaluation.md, Speed of the original).
ORIGINAL_STEPS_PER_S = 17_000
GOALS = [str(g) for g in achievable_goals()]


def env_spec(backend: str) -> tuple[str, dict[str, Any]]:
    """(env id, extra make kwargs) of a benchmark backend name."""
    if backend == "physics-tree":
        from imagine_phys.envs.physics_config import PhysicsConfig

        return ENV_IDS["physics"], {"physics": PhysicsConfig(broadphase="tree")}
    return ENV_IDS[backend], {}


def timed(fn: Callable[[], int]) -> tuple[float, float]:
    """(wall-clock env-steps/s, CPU env-steps/s) of ``fn``, which returns the env-steps it ran."""
    wall, cpu = time.perf_counter(), time.process_time()
    steps = fn()
    return steps / (time.perf_counter() - wall), steps / max(time.process_time() - cpu, 1e-9)


def bench_single(backend: str, steps: int, seed: int) -> tuple[float, float]:
    """Steps/s of one env through ``gymnasium.make`` (wrappers included)."""
    env_id, kwargs = env_spec(backend)
    env = gym.make(env_id, **kwargs)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps, 3)).astype(np.float32)
    goals = [GOALS[i] for i in rng.integers(0, len(GOALS), size=steps // 50 + 2)]
    env.reset(seed=seed, options={"goal": goals[0]})

    def run() -> int:
        episodes, described = 1, 0
        for action in actions:
            *_, truncated, info = env.step(action)
            if truncated:
                described += len(info["descriptions"])
                env.reset(options={"goal": goals[episodes]})
                episodes += 1
        assert described > 0 or steps < 50
        return steps

    rates = timed(run)
    env.close()
    return rates


def bench_vector(backend: str, num_envs: int, steps: int, seed: int) -> tuple[float, float]:
    """Env-steps/s of ``make_vec`` with ``num_envs`` arenas (same-step autoresets with the same goal)."""
    env_id, kwargs = env_spec(backend)
    env = gym.make_vec(env_id, num_envs=num_envs, **kwargs)
    rng = np.random.default_rng(seed)
    batches = max(1, steps // num_envs)
    actions = rng.uniform(-1, 1, size=(min(batches, 200), num_envs, 3)).astype(np.float32)
    goals = [GOALS[i] for i in rng.integers(0, len(GOALS), size=num_envs)]
    env.reset(seed=seed, options={"goals": goals})

    def run() -> int:
        for t in range(batches):
            env.step(actions[t % len(actions)])
        return batches * num_envs

    rates = timed(run)
    env.close()
    return rates


def available(backend: str) -> str | None:
    """``None`` if the backend can be built, else the reason."""
    try:
        env_id, kwargs = env_spec(backend)
        gym.make(env_id, **kwargs).reset(seed=0)
    except Exception as error:  # any failure means: skip these rows, and say why
        return f"{type(error).__name__}: {error}"
    return None


def side_by_side(rows: list[dict], backends: list[str]) -> list[dict]:
    """One entry per (mode, N): each backend's wall and CPU rates and their ratios to kinematic."""
    table: dict[tuple[str, int], dict] = {}
    for r in rows:
        entry = table.setdefault((r["mode"], r["num_envs"]), {"mode": r["mode"], "num_envs": r["num_envs"]})
        entry[r["backend"]] = {"steps_per_s": r["steps_per_s"], "cpu_steps_per_s": r["cpu_steps_per_s"]}
    for entry in table.values():
        base = entry.get("kinematic")
        for backend in backends:
            if backend != "kinematic" and base and backend in entry:
                entry[f"{backend}/kinematic"] = entry[backend]["steps_per_s"] / base["steps_per_s"]
                entry[f"{backend}/kinematic (cpu)"] = entry[backend]["cpu_steps_per_s"] / base["cpu_steps_per_s"]
    return list(table.values())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backends", default="kinematic", help="comma-separated: kinematic,physics,physics-tree")
    parser.add_argument("--sizes", default="1,64,256,1024", help="make_vec num_envs values")
    parser.add_argument("--steps", type=int, default=200_000, help="env-steps per vector measurement")
    parser.add_argument("--single-steps", type=int, default=50_000, help="steps of the single-env measurement")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs (the machine is shared)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/results/bench_envs.json"))
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    backends: list[str] = []
    skipped: dict[str, str] = {}
    for backend in args.backends.split(","):
        reason = available(backend)
        if reason is None:
            backends.append(backend)
        else:
            print(f"skipping {backend}: {reason}")
            skipped[backend] = reason
    runs: list[tuple[str, str, int, Callable[[], tuple[float, float]]]] = []
    for backend in backends:
        kinematic = backend == "kinematic"
        single_steps = args.single_steps if kinematic else max(1000, args.single_steps // 10)
        vector_steps = args.steps if kinematic else max(5000, args.steps // 10)
        runs.append(("single", backend, 1, functools.partial(bench_single, backend, single_steps, args.seed)))
        runs += [("make_vec", backend, n, functools.partial(bench_vector, backend, n, max(vector_steps, 50 * n),
                                                            args.seed)) for n in sizes]
    load_before = os.getloadavg()
    best: dict[tuple[str, str, int], list[float]] = {}
    for _ in range(args.repeats):  # interleaved: every backend sees the same bursts of load
        for mode, backend, n, fn in runs:
            wall, cpu = fn()
            previous = best.get((mode, backend, n), [0.0, 0.0])
            best[(mode, backend, n)] = [max(previous[0], wall), max(previous[1], cpu)]
    load_after = os.getloadavg()
    rows = [{"backend": b, "mode": m, "num_envs": n, "steps_per_s": w, "cpu_steps_per_s": c,
             "us_per_env_step": 1e6 / w} for (m, b, n), (w, c) in best.items()]
    by_key = {(r["mode"], r["num_envs"]): r for r in rows if r["backend"] == "kinematic"}
    for r in rows:
        base = by_key.get((r["mode"], r["num_envs"]))
        r["vs_kinematic"] = r["steps_per_s"] / base["steps_per_s"] if base else None
        r["vs_kinematic_cpu"] = r["cpu_steps_per_s"] / base["cpu_steps_per_s"] if base else None
        r["vs_original"] = r["steps_per_s"] / ORIGINAL_STEPS_PER_S
    header = ("backend", "mode", "N", "env-steps/s", "cpu", "us/step", "vs kin.", "cpu", "vs orig.")
    print("{:12s} {:9s} {:>5s} {:>12s} {:>12s} {:>8s} {:>8s} {:>6s} {:>8s}".format(*header))
    for r in rows:
        ratio = "" if r["vs_kinematic"] is None else f"{r['vs_kinematic']:.3f}"
        cpu_ratio = "" if r["vs_kinematic_cpu"] is None else f"{r['vs_kinematic_cpu']:.3f}"
        print(f"{r['backend']:12s} {r['mode']:9s} {r['num_envs']:5d} {r['steps_per_s']:12,.0f} "
              f"{r['cpu_steps_per_s']:12,.0f} {r['us_per_env_step']:8.2f} {ratio:>8s} {cpu_ratio:>6s} "
              f"{r['vs_original']:8.1f}")
    table = side_by_side(rows, backends)
    others = [b for b in backends if b != "kinematic"]
    if "kinematic" in backends and others:
        print("\nside by side (env-steps/s, wall | cpu)")
        print(f"{'mode':9s} {'N':>5s} {'kinematic':>23s} " + " ".join(f"{b:>23s} {'ratio':>13s}" for b in others))
        for entry in table:
            kin = entry["kinematic"]
            cells = [f"{entry[b]['steps_per_s']:>11,.0f} |{entry[b]['cpu_steps_per_s']:>10,.0f} "
                     f"{entry[f'{b}/kinematic']:>6.3f} |{entry[f'{b}/kinematic (cpu)']:>6.3f}" for b in others]
            print(f"{entry['mode']:9s} {entry['num_envs']:5d} {kin['steps_per_s']:>11,.0f} |"
                  f"{kin['cpu_steps_per_s']:>10,.0f} " + " ".join(cells))
    result = {
        "rows": rows, "side_by_side": table, "skipped": skipped, "episode_steps": 50, "repeats": args.repeats,
        "load_average_1_5_15min": {"before": load_before, "after": load_after},
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
                    "gymnasium": gym.__version__, "processor": platform.processor() or platform.machine()},
        "note": "best of `repeats` interleaved runs; resets (goal-organised scenes) and final descriptions "
                "included; steps_per_s is wall-clock, cpu_steps_per_s counts this process's CPU time only",
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
