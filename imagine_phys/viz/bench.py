"""What recording costs next to simulating: ``python -m imagine_phys.viz.bench [--episodes N] [--json out.json]``.

The same seeded episodes (random actions, a goal-organised scene) run on the env wrapped in
:class:`~imagine_phys.viz.wrappers.RecordEpisodes` (``every=1``, the file written and closed). Inside the recorder
the env is wrapped again by a timer, so one run splits its cost into *simulation* (the env's ``reset`` and ``step``,
gymnasium's wrappers included) and *recording* (everything else: buffering, debug draw, decoding, sending, closing
the file). Both are measured in CPU time: simulation as the main thread's CPU time inside the env calls, recording
as the whole process's CPU time (Rerun's background encoder and writer threads included) minus simulation, minus
the same remainder of a run with the timer but no recorder (the loop and the timer themselves); this ratio holds
on a busy shared machine where wall time does not. Wall-clock figures and a bare run of the env (no recorder) are
reported alongside. The physics backend is measured with and without the debug-draw layer.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import imagine_phys  # noqa: F401  (registers the envs)
from imagine_phys.viz.wrappers import RecordEpisodes

ENV_IDS = {"kinematic": "ImaginePhys/PlaygroundKinematic-v0", "physics": "ImaginePhys/PlaygroundPhysics-v0"}
GOAL = "Grow any plant"


def run_episodes(env: gym.Env, episodes: int, seed: int = 0) -> float:
    """Seconds to run ``episodes`` seeded episodes of random actions (and close the env)."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(episodes, 64, 3)).astype(np.float32)
    start = time.perf_counter()
    for e in range(episodes):
        env.reset(seed=seed + e, options={"goal": GOAL})
        t, done = 0, False
        while not done:
            _, _, terminated, truncated, _ = env.step(actions[e, t])
            done, t = terminated or truncated, t + 1
    env.close()
    return time.perf_counter() - start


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


def _remainders(timed: TimedEnv, episodes: int, wrap: Any) -> tuple[float, float]:
    """Wall and CPU seconds of a run spent outside the env calls; ``wrap`` builds the recorder around ``timed``."""
    env = wrap(timed) if wrap is not None else timed
    cpu = time.process_time()
    wall = run_episodes(env, episodes)
    cpu = time.process_time() - cpu
    return wall - timed.seconds, cpu - timed.cpu_seconds


def measure(backend: str, episodes: int, repeats: int, draw_physics: bool = True) -> dict[str, float]:
    """Median simulation and recording cost per episode (CPU and wall), their ratios, and a bare run."""
    rows: dict[str, list[float]] = {k: [] for k in ("bare", "sim", "rec", "sim_cpu", "rec_cpu", "ratio", "ratio_cpu",
                                                    "size")}
    with tempfile.TemporaryDirectory(prefix="imagine-phys-bench-") as tmp:
        for r in range(repeats):
            rows["bare"].append(run_episodes(gym.make(ENV_IDS[backend]), episodes))
            base_wall, base_cpu = _remainders(TimedEnv(gym.make(ENV_IDS[backend])), episodes, None)
            path = Path(tmp) / f"{backend}_{r}.rrd"
            timed = TimedEnv(gym.make(ENV_IDS[backend]))
            wall, cpu = _remainders(
                timed, episodes, lambda env, p=path: RecordEpisodes(env, p, draw_physics=draw_physics)
            )
            rec_wall, rec_cpu = max(wall - base_wall, 0.0), max(cpu - base_cpu, 0.0)
            rows["sim"].append(timed.seconds)
            rows["rec"].append(rec_wall)
            rows["sim_cpu"].append(timed.cpu_seconds)
            rows["rec_cpu"].append(rec_cpu)
            rows["ratio"].append(rec_wall / timed.seconds)
            rows["ratio_cpu"].append(rec_cpu / timed.cpu_seconds)
            rows["size"].append(path.stat().st_size)
    med = {k: statistics.median(v) for k, v in rows.items()}
    per_ep = 1e3 / episodes
    return {
        "episodes": episodes,
        "repeats": repeats,
        "bare_ms_per_episode": per_ep * med["bare"],
        "simulation_ms_per_episode": per_ep * med["sim"],
        "recording_ms_per_episode": per_ep * med["rec"],
        "recording_over_simulation": med["ratio"],
        "simulation_cpu_ms_per_episode": per_ep * med["sim_cpu"],
        "recording_cpu_ms_per_episode": per_ep * med["rec_cpu"],
        "recording_over_simulation_cpu": med["ratio_cpu"],
        "kib_per_episode": med["size"] / 1024 / episodes,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args(argv)
    results = {
        "kinematic": measure("kinematic", args.episodes, args.repeats),
        "physics (semantic layer only)": measure("physics", args.episodes, args.repeats, draw_physics=False),
        "physics (with debug draw)": measure("physics", args.episodes, args.repeats, draw_physics=True),
    }
    for name, r in results.items():
        print(
            f"{name:30s} CPU: simulation {r['simulation_cpu_ms_per_episode']:6.2f} ms/ep, recording "
            f"{r['recording_cpu_ms_per_episode']:6.3f} ms/ep = {100 * r['recording_over_simulation_cpu']:5.1f}% | "
            f"wall: {r['simulation_ms_per_episode']:6.2f} (bare run {r['bare_ms_per_episode']:6.2f}) and "
            f"{r['recording_ms_per_episode']:6.3f} ms/ep = {100 * r['recording_over_simulation']:5.1f}% | "
            f"{r['kib_per_episode']:5.1f} KiB/ep"
        )
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
