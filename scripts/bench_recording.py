"""What recording an episode to Rerun costs next to simulating it (the target: at most 10 %).

The same seeded episodes run on an env wrapped in ``RecordEpisodes`` (``every=1``, the file written and closed)
and on the bare env. Inside the recorder the env is wrapped by a timer, so one run splits its cost into
*simulation* (the env's ``reset`` and ``step``, gymnasium's own wrappers included) and *recording* (everything
else: buffering, tracing the Space, decoding, sending, Rerun's encoder and writer threads, closing the file).
Both are CPU time: simulation as the main thread's CPU time inside the env calls, recording as the whole
process's CPU time minus simulation, minus the same remainder of a run with the timer but no recorder (the loop,
the policy and the timer). CPU time holds on a busy shared machine where wall time does not; wall-clock figures
are reported too. Repeats are interleaved and the median ratio is kept.

Policies: ``random`` (uniform actions: the agent moves and the gripper toggles at almost every step, the worst case
for a recorder that sends what changes) and ``expert`` (the scripted expert on Grasp/Grow/Go goals: grasps, carries
and grows, as a trained agent does). Physics rows: the semantic layer only, with the debug-draw layer traced per
step (the default), and with Chipmunk's own debug-draw traversal every step (``draw_physics="traversal"``).

    python scripts/bench_recording.py [--episodes 300] [--repeats 5] [--json docs/results/bench_recording.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import imagine_phys  # noqa: F401  (registers the envs)
from imagine_phys.expert import ScriptedExpert
from imagine_phys.viz.wrappers import RecordEpisodes

ENV_IDS = {"kinematic": "ImaginePhys/PlaygroundKinematic-v0", "physics": "ImaginePhys/PlaygroundPhysics-v0"}
EXPERT_GOALS = ("Grasp any animal", "Grow any plant", "Go top left", "Grow red animal", "Grasp blue furniture")
CASES = (  # name, backend, draw_physics
    ("kinematic", "kinematic", False),
    ("physics: semantic layer", "physics", False),
    ("physics: + debug draw (trace)", "physics", True),
    ("physics: + debug draw (traversal)", "physics", "traversal"),
)


class TimedEnv(gym.Wrapper):
    """Accumulates the wall time and the thread CPU time spent in the wrapped env's ``reset`` and ``step``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.seconds = 0.0
        self.cpu_seconds = 0.0

    def reset(self, **kwargs: Any) -> Any:
        start, cpu = time.perf_counter(), time.thread_time()
        out = self.env.reset(**kwargs)
        self.cpu_seconds += time.thread_time() - cpu
        self.seconds += time.perf_counter() - start
        return out

    def step(self, action: Any) -> Any:
        start, cpu = time.perf_counter(), time.thread_time()
        out = self.env.step(action)
        self.cpu_seconds += time.thread_time() - cpu
        self.seconds += time.perf_counter() - start
        return out


def run_episodes(env: gym.Env, episodes: int, policy: str, seed: int = 0) -> float:
    """Wall seconds to run ``episodes`` seeded episodes (and close the env)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(episodes, 64, 3)).astype(np.float32)
    expert = ScriptedExpert() if policy == "expert" else None
    playground = env.unwrapped.playground
    start = time.perf_counter()
    for e in range(episodes):
        goal = EXPERT_GOALS[e % len(EXPERT_GOALS)] if expert is not None else "Grow any plant"
        env.reset(seed=seed + e, options={"goal": goal})
        t, done = 0, False
        while not done:
            action = expert.act(playground)[0] if expert is not None else actions[e, t]
            _, _, terminated, truncated, _ = env.step(action)
            done, t = terminated or truncated, t + 1
    env.close()
    return time.perf_counter() - start


def _remainders(timed: TimedEnv, episodes: int, policy: str, wrap: Callable | None) -> tuple[float, float]:
    """Wall and CPU seconds of a run spent outside the env calls; ``wrap`` builds the recorder around ``timed``."""
    env = wrap(timed) if wrap is not None else timed
    cpu = time.process_time()
    wall = run_episodes(env, episodes, policy)
    return wall - timed.seconds, time.process_time() - cpu - timed.cpu_seconds


def measure_once(backend: str, draw: bool | str, policy: str, episodes: int, path: Path) -> dict[str, float]:
    """One repeat: a run with the timer only, then one recorded; their simulation and recording costs."""
    base_wall, base_cpu = _remainders(TimedEnv(gym.make(ENV_IDS[backend])), episodes, policy, None)
    timed = TimedEnv(gym.make(ENV_IDS[backend]))
    wall, cpu = _remainders(timed, episodes, policy, lambda env: RecordEpisodes(env, path, draw_physics=draw))
    rec_wall, rec_cpu = max(wall - base_wall, 0.0), max(cpu - base_cpu, 0.0)
    return {"sim": timed.seconds, "rec": rec_wall, "sim_cpu": timed.cpu_seconds, "rec_cpu": rec_cpu,
            "ratio": rec_wall / timed.seconds, "ratio_cpu": rec_cpu / timed.cpu_seconds, "size": path.stat().st_size}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300, help="episodes per run (50 steps each)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--policies", default="random,expert")
    parser.add_argument("--json", type=Path, default=Path("docs/results/bench_recording.json"))
    args = parser.parse_args(argv)
    policies = args.policies.split(",")
    rows: dict[tuple[str, str], list[dict[str, float]]] = {}
    with tempfile.TemporaryDirectory(prefix="imagine-phys-bench-") as tmp:
        for r in range(args.repeats):  # interleaved: a burst of load hits every case alike
            for policy in policies:
                for name, backend, draw in CASES:
                    episodes = args.episodes if draw != "traversal" else max(args.episodes // 5, 20)
                    path = Path(tmp) / f"{r}.rrd"
                    rows.setdefault((policy, name), []).append(measure_once(backend, draw, policy, episodes, path))
    results = []
    print(f"{'policy':8s} {'case':36s} {'sim ms/ep':>10s} {'rec ms/ep':>10s} {'rec/sim CPU':>12s} "
          f"{'rec/sim wall':>13s} {'KiB/ep':>7s}")
    for (policy, name), runs in rows.items():
        episodes = args.episodes if "traversal" not in name else max(args.episodes // 5, 20)
        med = {k: statistics.median(run[k] for run in runs) for k in runs[0]}
        row = {
            "policy": policy, "case": name, "episodes": episodes, "repeats": args.repeats,
            "simulation_cpu_ms_per_episode": 1e3 * med["sim_cpu"] / episodes,
            "recording_cpu_ms_per_episode": 1e3 * med["rec_cpu"] / episodes,
            "recording_over_simulation_cpu": med["ratio_cpu"],
            "recording_over_simulation_wall": med["ratio"],
            "ratio_cpu_per_repeat": [run["ratio_cpu"] for run in runs],
            "kib_per_episode": med["size"] / 1024 / episodes,
        }
        results.append(row)
        print(f"{policy:8s} {name:36s} {row['simulation_cpu_ms_per_episode']:10.3f} "
              f"{row['recording_cpu_ms_per_episode']:10.3f} {100 * med['ratio_cpu']:11.1f}% "
              f"{100 * med['ratio']:12.1f}% {row['kib_per_episode']:7.1f}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        meta = {"machine": platform.machine(), "python": platform.python_version(), "cpus": os.cpu_count()}
        args.json.write_text(json.dumps({"meta": meta, "rows": results}, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
