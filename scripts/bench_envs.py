"""Env-steps per second of the Playground: the single env (``gymnasium.make``) and ``make_vec`` at several N.

Every episode lasts 50 steps and starts with a reset organised for a random goal of G_A (autoresets in the vector
env, ``reset(options={"goal": ...})`` in the single env); the final step's descriptions are included. Actions are
uniform random. Prints a table and writes JSON (default ``docs/results/bench_envs.json``).

    python scripts/bench_envs.py                                # kinematic rows
    python scripts/bench_envs.py --backends kinematic,physics  # adds physics rows and their ratio to kinematic
"""

from __future__ import annotations

import argparse
import functools
import importlib
import json
import os
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import imagine_phys  # noqa: F401  (registers the envs)
from grammar.goals import achievable_goals
from imagine_phys.envs.registry import ENVS

ENV_IDS = {entry.backend: entry.id for entry in ENVS}
#: The original kinematic Playground end to end on one core (SPEC §7).
ORIGINAL_STEPS_PER_S = 17_000
GOALS = [str(g) for g in achievable_goals()]


def bench_single(env_id: str, steps: int, seed: int) -> float:
    """Steps/s of one env through ``gymnasium.make`` (wrappers included)."""
    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps, 3)).astype(np.float32)
    goals = [GOALS[i] for i in rng.integers(0, len(GOALS), size=steps // 50 + 2)]
    env.reset(seed=seed, options={"goal": goals[0]})
    episodes, described = 1, 0
    start = time.perf_counter()
    for action in actions:
        *_, truncated, info = env.step(action)
        if truncated:
            described += len(info["descriptions"])
            env.reset(options={"goal": goals[episodes]})
            episodes += 1
    elapsed = time.perf_counter() - start
    env.close()
    assert described > 0 or steps < 50
    return steps / elapsed


def bench_vector(env_id: str, num_envs: int, steps: int, seed: int) -> float:
    """Env-steps/s of ``make_vec`` with ``num_envs`` arenas (same-step autoresets with the same goal)."""
    env = gym.make_vec(env_id, num_envs=num_envs)
    rng = np.random.default_rng(seed)
    batches = max(1, steps // num_envs)
    actions = rng.uniform(-1, 1, size=(min(batches, 200), num_envs, 3)).astype(np.float32)
    goals = [GOALS[i] for i in rng.integers(0, len(GOALS), size=num_envs)]
    env.reset(seed=seed, options={"goals": goals})
    start = time.perf_counter()
    for t in range(batches):
        env.step(actions[t % len(actions)])
    elapsed = time.perf_counter() - start
    env.close()
    return batches * num_envs / elapsed


def available(backend: str) -> str | None:
    """``None`` if the backend can be built, else the reason."""
    try:
        if backend == "physics":
            importlib.import_module("imagine_phys.envs.physics_sim")
        gym.make(ENV_IDS[backend]).reset(seed=0)
    except Exception as error:  # any failure means: skip these rows, and say why
        return f"{type(error).__name__}: {error}"
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backends", default="kinematic", help="comma-separated: kinematic,physics")
    parser.add_argument("--sizes", default="1,64,256,1024", help="make_vec num_envs values")
    parser.add_argument("--steps", type=int, default=200_000, help="env-steps per vector measurement")
    parser.add_argument("--single-steps", type=int, default=50_000, help="steps of the single-env measurement")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs (the machine is shared)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/results/bench_envs.json"))
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    rows: list[dict] = []
    skipped: dict[str, str] = {}
    for backend in args.backends.split(","):
        reason = available(backend)
        if reason is not None:
            print(f"skipping {backend}: {reason}")
            skipped[backend] = reason
            continue
        env_id = ENV_IDS[backend]
        single_steps = args.single_steps if backend == "kinematic" else max(1000, args.single_steps // 10)
        vector_steps = args.steps if backend == "kinematic" else max(5000, args.steps // 10)
        runs = [("single", 1, functools.partial(bench_single, env_id, single_steps, args.seed))]
        runs += [("make_vec", n, functools.partial(bench_vector, env_id, n, max(vector_steps, 50 * n), args.seed))
                 for n in sizes]
        for mode, n, fn in runs:
            rate = max(fn() for _ in range(args.repeats))
            rows.append({"backend": backend, "mode": mode, "num_envs": n, "steps_per_s": rate,
                         "us_per_env_step": 1e6 / rate})
    by_key = {(r["mode"], r["num_envs"]): r["steps_per_s"] for r in rows if r["backend"] == "kinematic"}
    for r in rows:
        base = by_key.get((r["mode"], r["num_envs"]))
        r["vs_kinematic"] = r["steps_per_s"] / base if base else None
        r["vs_original"] = r["steps_per_s"] / ORIGINAL_STEPS_PER_S
    header = ("backend", "mode", "N", "env-steps/s", "us/step", "vs kin.", "vs orig.")
    print("{:10s} {:9s} {:>5s} {:>12s} {:>8s} {:>8s} {:>8s}".format(*header))
    for r in rows:
        ratio = "" if r["vs_kinematic"] is None else f"{r['vs_kinematic']:.3f}"
        print(f"{r['backend']:10s} {r['mode']:9s} {r['num_envs']:5d} {r['steps_per_s']:12,.0f} "
              f"{r['us_per_env_step']:8.2f} {ratio:>8s} {r['vs_original']:8.1f}")
    result = {
        "rows": rows, "skipped": skipped, "episode_steps": 50, "repeats": args.repeats,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
                    "gymnasium": gym.__version__, "processor": platform.processor() or platform.machine()},
        "note": "best of `repeats` runs; resets (goal-organised scenes) and final descriptions included",
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
