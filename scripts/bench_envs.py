"""Env-steps per second of the Playground: the single env (``gymnasium.make``) and ``make_vec`` at several N.

Every episode lasts 50 steps and starts with a reset organised for a random goal of G_A (autoresets in the vector
env, ``reset(options={"goal": ...})`` in the single env); the final step's descriptions are included. Actions are
uniform random. The repeats of all measurements are interleaved (so that a burst of load on a shared machine hits
every backend alike) and the best of them is kept, both in wall-clock time and in this process's CPU time (which
a busy machine inflates much less). Prints the rows, a side-by-side table (kinematic, physics, their ratio) and
writes JSON (default ``docs/results/bench_envs.json``).

    python scripts/bench_envs.py                                # kinematic rows
    python scripts/bench_envs.py --backends kinematic,physics  # adds physics rows and their ratio to kinematic
    python scripts/bench_envs.py --backends physics --sizes 256,1024,4096 --threads 1,2 --seconds 3 \\
        --json /tmp/scaling.json                                # physics at scale: cost per arena, speed-up

Backends: ``kinematic``, ``physics`` (the default ``PhysicsConfig``) and ``physics-tree`` (the same with Chipmunk's
bounding-box broadphase: faster, but arena i of N is no longer arena i alone; see ``PhysicsConfig.broadphase``).

Physics at scale (``--threads``, a list of ``PhysicsConfig.threads`` values; ``--arenas-per-space``): every physics
row is measured at every thread count, in the same interleaved rounds. The scaling table gives, per backend and
thread count, the cost per arena-step at each N and its ratio to the cost at ``--reference-size`` (256), and the
wall-clock speed-up of each thread count over one thread at the same N. The CPU rate counts the CPU time of all
threads. Then a short trajectory (``--identity-steps``, an autoreset included) of ``make_vec`` at the largest N is
run in one Space on one thread and in blocks of Spaces at every thread count: observations, rewards and the
backend's state must be bit-identical (printed; the exit status is 1 if they are not).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import imagine_phys  # noqa: F401  (registers the envs)
from grammar.goals import achievable_goals
from imagine_phys.envs.registry import ENVS
from imagine_phys.experiments.machine import cpu_model

ENV_IDS = {entry.backend.value: entry.id for entry in ENVS}
#: The original kinematic Playground end to end on one core (docs/evaluation.md, Speed of the original).
ORIGINAL_STEPS_PER_S = 17_000
GOALS = [str(g) for g in achievable_goals()]


def env_spec(backend: str, threads: int = 1, arenas_per_space: int | None = None) -> tuple[str, dict[str, Any]]:
    """(env id, extra make kwargs) of a benchmark backend name; physics backends step their Spaces with
    ``threads`` threads, ``arenas_per_space`` arenas per Space (``None``: the default)."""
    if backend == "kinematic":
        return ENV_IDS[backend], {}
    from imagine_phys.envs.physics_config import PhysicsConfig

    config = PhysicsConfig(broadphase="tree") if backend == "physics-tree" else PhysicsConfig()
    config = replace(config, threads=threads)
    if arenas_per_space is not None:
        config = replace(config, arenas_per_space=arenas_per_space)
    return ENV_IDS["physics" if backend == "physics-tree" else backend], {"physics": config}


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


def bench_vector(
    backend: str, num_envs: int, steps: int, seed: int, threads: int = 1, arenas_per_space: int | None = None,
    seconds: float | None = None,
) -> tuple[float, float]:
    """Env-steps/s of ``make_vec`` with ``num_envs`` arenas (same-step autoresets with the same goal): ``steps``
    env-steps, or with ``seconds``, whole batches until that much wall-clock time has passed (at least 2)."""
    env_id, kwargs = env_spec(backend, threads, arenas_per_space)
    env = gym.make_vec(env_id, num_envs=num_envs, **kwargs)
    rng = np.random.default_rng(seed)
    batches = max(1, steps // num_envs)
    actions = rng.uniform(-1, 1, size=(min(batches, 200), num_envs, 3)).astype(np.float32)
    goals = [GOALS[i] for i in rng.integers(0, len(GOALS), size=num_envs)]
    env.reset(seed=seed, options={"goals": goals})

    def run() -> int:
        if seconds is not None:
            end, t = time.perf_counter() + seconds, 0
            while t < 2 or time.perf_counter() < end:
                env.step(actions[t % len(actions)])
                t += 1
            return t * num_envs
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


def trajectory(
    backend: str, num_envs: int, steps: int, seed: int, threads: int, arenas_per_space: int | None
) -> list[np.ndarray]:
    """Observations, rewards and the backend's state (agent, objects, sizes, held, gripper) after every step of a
    seeded random-action run of ``make_vec`` (autoresets included), as one list of arrays to compare."""
    env_id, kwargs = env_spec(backend, threads, arenas_per_space)
    env = gym.make_vec(env_id, num_envs=num_envs, **kwargs)
    rng = np.random.default_rng(seed)
    goals = [GOALS[i] for i in rng.integers(0, len(GOALS), size=num_envs)]
    obs, _ = env.reset(seed=seed, options={"goals": goals})
    b = env.unwrapped.backend  # type: ignore[attr-defined]
    out = [obs]
    for _ in range(steps):
        obs, reward, _, _, _ = env.step(rng.uniform(-1, 1, size=(num_envs, 3)).astype(np.float32))
        out += [obs, reward, b.agent_pos.copy(), b.obj_pos.copy(), b.obj_size.copy(), b.held.copy(),
                b.gripper_closed.copy()]
    env.close()
    return out


def check_identity(
    backend: str, num_envs: int, steps: int, seed: int, threads: list[int], arenas_per_space: int | None
) -> dict[str, Any]:
    """Is a short trajectory in blocks of Spaces, at every thread count, bit-identical to one Space on one thread?
    The blocks are those of the benchmark, or (when N arenas fit in one) a quarter of N per Space."""
    from imagine_phys.envs.physics_config import PhysicsConfig

    per = arenas_per_space if arenas_per_space is not None else PhysicsConfig().arenas_per_space
    if per >= num_envs:
        per = max(1, math.ceil(num_envs / 4))
    reference = trajectory(backend, num_envs, steps, seed, 1, num_envs)
    same = {}
    for t in threads:
        other = trajectory(backend, num_envs, steps, seed, t, per)
        same[t] = all(np.array_equal(a, b) for a, b in zip(reference, other, strict=True))
    return {"backend": backend, "num_envs": num_envs, "steps": steps, "arenas_per_space": per,
            "spaces": math.ceil(num_envs / per), "identical_by_threads": same, "identical": all(same.values())}


def scaling(rows: list[dict[str, Any]], reference_size: int, arenas_per_space: int | None) -> list[dict[str, Any]]:
    """Per physics backend, thread count and N: the Spaces and the threads that step them, the cost per arena-step
    (wall and CPU), its ratio to the cost at ``reference_size`` (same backend and threads), and the wall-clock
    speed-up over one thread at the same N."""
    from imagine_phys.envs.physics_config import PhysicsConfig
    from imagine_phys.envs.physics_sim import worker_threads

    vec = {(r["backend"], r["threads"], r["num_envs"]): r for r in rows
           if r["mode"] == "make_vec" and r["backend"] != "kinematic"}
    out = []
    for (backend, threads, n), r in vec.items():
        ref, one = vec.get((backend, threads, reference_size)), vec.get((backend, 1, n))
        config = PhysicsConfig(threads=threads)
        if arenas_per_space is not None:
            config = replace(config, arenas_per_space=arenas_per_space)
        spaces = math.ceil(n / config.arenas_per_space)
        out.append({
            "backend": backend, "threads": threads, "num_envs": n, "spaces": spaces,
            "threads_used": worker_threads(config, spaces), "us_per_env_step": r["us_per_env_step"],
            "cpu_us_per_env_step": 1e6 / r["cpu_steps_per_s"],
            f"vs_n{reference_size}": r["us_per_env_step"] / ref["us_per_env_step"] if ref else None,
            f"vs_n{reference_size}_cpu": ref["cpu_steps_per_s"] / r["cpu_steps_per_s"] if ref else None,
            "speedup_vs_1_thread": r["steps_per_s"] / one["steps_per_s"] if one else None,
        })
    return out


def cell(x: float | None, width: int) -> str:
    """A ratio right-aligned in ``width`` characters, ``-`` when there is none."""
    return f"{x:{width}.3f}" if x is not None else " " * (width - 1) + "-"


def side_by_side(rows: list[dict[str, Any]], backends: list[str]) -> list[dict[str, Any]]:
    """One entry per (mode, N): each backend's wall and CPU rates (on one thread) and their ratios to kinematic."""
    table: dict[tuple[str, int], dict[str, Any]] = {}
    for r in rows:
        if r["threads"] != 1:
            continue
        entry = table.setdefault((r["mode"], r["num_envs"]), {"mode": r["mode"], "num_envs": r["num_envs"]})
        entry[r["backend"]] = {"steps_per_s": r["steps_per_s"], "cpu_steps_per_s": r["cpu_steps_per_s"]}
    for entry in table.values():
        base = entry.get("kinematic")
        for backend in backends:
            if backend != "kinematic" and base and backend in entry:
                entry[f"{backend}/kinematic"] = entry[backend]["steps_per_s"] / base["steps_per_s"]
                entry[f"{backend}/kinematic (cpu)"] = entry[backend]["cpu_steps_per_s"] / base["cpu_steps_per_s"]
    return list(table.values())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backends", default="kinematic", help="comma-separated: kinematic,physics,physics-tree")
    parser.add_argument("--sizes", default="1,64,256,1024", help="make_vec num_envs values")
    parser.add_argument("--steps", type=int, default=200_000, help="env-steps per vector measurement")
    parser.add_argument("--single-steps", type=int, default=50_000, help="steps of the single-env measurement")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs (the machine is shared)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", default="1", help="comma-separated PhysicsConfig.threads values (physics rows)")
    parser.add_argument("--arenas-per-space", type=int, default=None, help="PhysicsConfig.arenas_per_space")
    parser.add_argument("--seconds", type=float, default=None,
                        help="wall-clock seconds per vector measurement (instead of --steps)")
    parser.add_argument("--reference-size", type=int, default=256, help="N the cost per arena is compared with")
    parser.add_argument("--identity-steps", type=int, default=60, help="steps of the bit-identity check (0: none)")
    parser.add_argument("--out", "--json", type=Path, default=Path("docs/results/bench_envs.json"),
                        help="where the JSON goes")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    thread_counts = [int(t) for t in args.threads.split(",")]
    backends: list[str] = []
    skipped: dict[str, str] = {}
    for backend in args.backends.split(","):
        reason = available(backend)
        if reason is None:
            backends.append(backend)
        else:
            print(f"skipping {backend}: {reason}")
            skipped[backend] = reason
    runs: list[tuple[str, str, int, int, Callable[[], tuple[float, float]]]] = []
    for backend in backends:
        kinematic = backend == "kinematic"
        single_steps = args.single_steps if kinematic else max(1000, args.single_steps // 10)
        vector_steps = args.steps if kinematic else max(5000, args.steps // 10)
        runs.append(("single", backend, 1, 1, functools.partial(bench_single, backend, single_steps, args.seed)))
        for threads in [1] if kinematic else thread_counts:
            runs += [("make_vec", backend, n, threads, functools.partial(
                bench_vector, backend, n, max(vector_steps, 50 * n), args.seed, threads, args.arenas_per_space,
                args.seconds)) for n in sizes]
    load_before = os.getloadavg()
    best: dict[tuple[str, str, int, int], list[float]] = {}
    for _ in range(args.repeats):  # interleaved: every backend sees the same bursts of load
        for mode, backend, n, threads, fn in runs:
            wall, cpu = fn()
            previous = best.get((mode, backend, n, threads), [0.0, 0.0])
            best[(mode, backend, n, threads)] = [max(previous[0], wall), max(previous[1], cpu)]
    load_after = os.getloadavg()
    rows: list[dict[str, Any]] = [
        {"backend": b, "mode": m, "num_envs": n, "threads": t, "steps_per_s": w, "cpu_steps_per_s": c,
         "us_per_env_step": 1e6 / w} for (m, b, n, t), (w, c) in best.items()
    ]
    by_key = {(r["mode"], r["num_envs"]): r for r in rows if r["backend"] == "kinematic"}
    for r in rows:
        base = by_key.get((r["mode"], r["num_envs"])) if r["threads"] == 1 else None
        r["vs_kinematic"] = r["steps_per_s"] / base["steps_per_s"] if base else None
        r["vs_kinematic_cpu"] = r["cpu_steps_per_s"] / base["cpu_steps_per_s"] if base else None
        r["vs_original"] = r["steps_per_s"] / ORIGINAL_STEPS_PER_S
    header = ("backend", "mode", "N", "thr", "env-steps/s", "cpu", "us/step", "vs kin.", "cpu", "vs orig.")
    print("{:12s} {:9s} {:>5s} {:>3s} {:>12s} {:>12s} {:>8s} {:>8s} {:>6s} {:>8s}".format(*header))
    for r in rows:
        ratio = "" if r["vs_kinematic"] is None else f"{r['vs_kinematic']:.3f}"
        cpu_ratio = "" if r["vs_kinematic_cpu"] is None else f"{r['vs_kinematic_cpu']:.3f}"
        print(f"{r['backend']:12s} {r['mode']:9s} {r['num_envs']:5d} {r['threads']:3d} {r['steps_per_s']:12,.0f} "
              f"{r['cpu_steps_per_s']:12,.0f} {r['us_per_env_step']:8.2f} {ratio:>8s} {cpu_ratio:>6s} "
              f"{r['vs_original']:8.1f}")
    scale = scaling(rows, args.reference_size, args.arenas_per_space)
    if scale:
        ref = args.reference_size
        print(f"\nphysics at scale: us per arena-step (wall | cpu of all threads), ratio to N={ref} (wall | cpu), "
              "speed-up over 1 thread (wall)")
        print(f"{'backend':12s} {'thr':>3s} {'N':>5s} {'Spaces':>6s} {'used':>4s} {'us/step':>8s} {'cpu':>7s} "
              f"{f'/N={ref}':>8s} {'cpu':>6s} {'speed-up':>8s}")
        for e in scale:
            print(f"{e['backend']:12s} {e['threads']:3d} {e['num_envs']:5d} {e['spaces']:6d} {e['threads_used']:4d} "
                  f"{e['us_per_env_step']:8.2f} "
                  f"{e['cpu_us_per_env_step']:7.2f} {cell(e[f'vs_n{ref}'], 8)} {cell(e[f'vs_n{ref}_cpu'], 6)} "
                  f"{cell(e['speedup_vs_1_thread'], 8)}")
    identity: list[dict[str, Any]] = []
    if args.identity_steps > 0 and (len(thread_counts) > 1 or args.arenas_per_space is not None):
        for backend in [b for b in backends if b != "kinematic"]:
            check = check_identity(backend, max(sizes), args.identity_steps, args.seed, thread_counts,
                                   args.arenas_per_space)
            identity.append(check)
            verdict = "bit-identical" if check["identical"] else "DIFFERENT"
            each = ", ".join(f"{t} ({'same' if ok else 'differs'})" for t, ok in check["identical_by_threads"].items())
            print(f"\n{backend}: {check['steps']} steps of make_vec, N={check['num_envs']}: one Space on 1 thread vs "
                  f"{check['spaces']} Spaces of {check['arenas_per_space']} on {each} threads: {verdict}")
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
        "rows": rows, "side_by_side": table, "scaling": scale, "identity": identity, "skipped": skipped,
        "episode_steps": 50, "repeats": args.repeats, "threads": thread_counts,
        "arenas_per_space": args.arenas_per_space, "seconds_per_measurement": args.seconds,
        "load_average_1_5_15min": {"before": load_before, "after": load_after},
        "machine": {"cpus": os.cpu_count(), "cpus_available": available_cpus(), "python": platform.python_version(),
                    "numpy": np.__version__, "cpu_model": cpu_model(),
                    "gymnasium": gym.__version__, "processor": platform.processor() or platform.machine()},
        "note": "best of `repeats` interleaved runs; resets (goal-organised scenes) and final descriptions "
                "included; steps_per_s is wall-clock, cpu_steps_per_s counts this process's CPU time only",
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0 if all(check["identical"] for check in identity) else 1


def available_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


if __name__ == "__main__":
    raise SystemExit(main())
