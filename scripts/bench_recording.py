"""What recording an episode to Rerun costs next to simulating it (the target: at most 10 %).

The same seeded episodes run on an env wrapped in ``RecordEpisodes`` (``every=1``, the file written and closed)
and on the bare env. Inside the recorder the env is wrapped by a timer, so one run splits its cost into
*simulation* (the env's ``reset`` and ``step``, gymnasium's own wrappers included) and *recording* (everything
else: buffering, tracing the Space, decoding, sending, Rerun's encoder and writer threads, closing the file).
Both are CPU time: simulation as the main thread's CPU time inside the env calls, recording as the whole
process's CPU time minus simulation, minus the same remainder of a run with the timer but no recorder (the loop,
the policy and the timer). CPU time holds on a busy shared machine where wall time does not.

Each case runs E/4 and E episodes: their difference is the cost of recording one more episode (the per-episode
cost, the column ``per episode``, compared with the target), and what remains of the short run is the fixed cost of
a recording (``fixed``: opening the file with its viewer layout, the static data, the first conversions, closing:
~15 ms, whatever its length). ``whole run`` is the ratio over the long run, fixed cost included. Repeats are
interleaved and medians kept; JSON has every repeat.

Policies: ``random`` (uniform actions: the agent moves and the gripper toggles at almost every step, the worst case
for a recorder that sends what changes) and ``expert`` (the scripted expert on Grasp/Grow/Go goals: grasps, carries
and grows, as a trained agent does). The expert's actions are computed once, in an untimed run, and replayed in
every timed run (the envs are deterministic, so the trajectories are the expert's): the policy's own cost, ~10× a
recording's, would otherwise drown the difference being measured in noise. Physics rows: the semantic layer only,
with the debug-draw layer traced per step (the default), and with Chipmunk's own debug-draw traversal every step
(``draw_physics="traversal"``).

    python scripts/bench_recording.py [--episodes 400] [--repeats 5] [--json docs/results/bench_recording.json]
"""

from __future__ import annotations

import argparse
import functools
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
from rich.progress import Progress, TimeElapsedColumn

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


def goal_of(policy: str, episode: int) -> str:
    return EXPERT_GOALS[episode % len(EXPERT_GOALS)] if policy == "expert" else "Grow any plant"


@functools.cache
def policy_actions(backend: str, policy: str, episodes: int, seed: int) -> np.ndarray:
    """(episodes, 64, 3) actions: uniform, or the scripted expert's along its own (untimed) run."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(episodes, 64, 3)).astype(np.float32)
    if policy == "expert":
        env, expert = gym.make(ENV_IDS[backend]), ScriptedExpert()
        for e in range(episodes):
            env.reset(seed=seed + e, options={"goal": goal_of(policy, e)})
            t, done = 0, False
            while not done:
                actions[e, t] = expert.act(env.unwrapped.playground)[0]
                _, _, terminated, truncated, _ = env.step(actions[e, t])
                done, t = terminated or truncated, t + 1
        env.close()
    return actions


def run_episodes(env: gym.Env, episodes: int, policy: str, backend: str, seed: int = 0) -> float:
    """Wall seconds to run ``episodes`` seeded episodes (and close the env)."""
    actions = policy_actions(backend, policy, episodes, seed)
    start = time.perf_counter()
    for e in range(episodes):
        env.reset(seed=seed + e, options={"goal": goal_of(policy, e)})
        t, done = 0, False
        while not done:
            _, _, terminated, truncated, _ = env.step(actions[e, t])
            done, t = terminated or truncated, t + 1
    env.close()
    return time.perf_counter() - start


def _remainders(
    timed: TimedEnv, episodes: int, policy: str, backend: str, wrap: Callable | None
) -> tuple[float, float]:
    """Wall and CPU seconds of a run spent outside the env calls; ``wrap`` builds the recorder around ``timed``."""
    env = wrap(timed) if wrap is not None else timed
    cpu = time.process_time()
    wall = run_episodes(env, episodes, policy, backend)
    return wall - timed.seconds, time.process_time() - cpu - timed.cpu_seconds


def measure_once(backend: str, draw: bool | str, policy: str, episodes: int, path: Path) -> dict[str, float]:
    """One repeat: a run with the timer only, then one recorded; their simulation and recording costs."""
    policy_actions(backend, policy, episodes, 0)  # before any clock starts (the seed run_episodes uses)
    base_wall, base_cpu = _remainders(TimedEnv(gym.make(ENV_IDS[backend])), episodes, policy, backend, None)
    timed = TimedEnv(gym.make(ENV_IDS[backend]))
    wall, cpu = _remainders(timed, episodes, policy, backend,
                            lambda env: RecordEpisodes(env, path, draw_physics=draw))
    rec_wall, rec_cpu = max(wall - base_wall, 0.0), max(cpu - base_cpu, 0.0)
    return {"sim": timed.seconds, "rec": rec_wall, "sim_cpu": timed.cpu_seconds, "rec_cpu": rec_cpu,
            "ratio": rec_wall / timed.seconds, "ratio_cpu": rec_cpu / timed.cpu_seconds, "size": path.stat().st_size}


def measure_case(backend: str, draw: bool | str, policy: str, episodes: int, path: Path) -> dict[str, float]:
    """One repeat of a case: runs of E/4 and E episodes. Their difference gives the cost of one more recorded
    episode (the marginal cost); the rest is the fixed cost of a recording (opening the file with its layout, the
    static data, closing it)."""
    short = max(episodes // 4, 1)
    a = measure_once(backend, draw, policy, short, path)
    b = measure_once(backend, draw, policy, episodes, path)
    marginal = max(b["rec_cpu"] - a["rec_cpu"], 0.0) / (episodes - short)
    sim = b["sim_cpu"] / episodes
    return {"sim_cpu": sim, "marginal_cpu": marginal, "fixed_cpu": max(a["rec_cpu"] - short * marginal, 0.0),
            "ratio_marginal": marginal / sim, "ratio_run": b["ratio_cpu"], "ratio_run_wall": b["ratio"],
            "size": (b["size"] - a["size"]) / (episodes - short)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=400, help="episodes of the long run (50 steps each)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--policies", default="random,expert")
    parser.add_argument("--json", type=Path, default=Path("docs/results/bench_recording.json"))
    args = parser.parse_args(argv)
    policies = args.policies.split(",")

    def length(draw: bool | str) -> int:
        return args.episodes if draw != "traversal" else max(args.episodes // 5, 20)

    rows: dict[tuple[str, str], list[dict[str, float]]] = {}
    with tempfile.TemporaryDirectory(prefix="imagine-phys-bench-") as tmp:
        path = Path(tmp) / "run.rrd"
        for policy in policies:  # warm-up (imports, first conversions), and the expert's actions computed
            for _, backend, draw in CASES:
                measure_once(backend, draw, policy, 10, path)
                policy_actions(backend, policy, length(draw), 0)
                policy_actions(backend, policy, max(length(draw) // 4, 1), 0)
        with Progress(*Progress.get_default_columns(), TimeElapsedColumn(), transient=True) as progress:
            task = progress.add_task("measuring", total=args.repeats * len(policies) * len(CASES))
            for _ in range(args.repeats):  # interleaved: a burst of load hits every case alike
                for policy in policies:
                    for name, backend, draw in CASES:
                        progress.update(task, description=f"{policy}: {name}")
                        rows.setdefault((policy, name), []).append(
                            measure_case(backend, draw, policy, length(draw), path))
                        progress.advance(task)
    results = []
    print(f"{'policy':7s} {'case':34s} {'sim':>7s} {'per episode':>11s} {'rec/sim':>8s} {'fixed':>8s} "
          f"{'whole run':>10s} {'KiB/ep':>7s}")
    print(f"{'':7s} {'':34s} {'ms/ep':>7s} {'ms/ep':>11s} {'':>8s} {'ms/run':>8s} {'rec/sim':>10s}")
    for (policy, name), runs in rows.items():
        med = {k: statistics.median(run[k] for run in runs) for k in runs[0]}
        row = {
            "policy": policy, "case": name, "episodes": length("traversal" if "traversal" in name else True),
            "repeats": args.repeats,
            "simulation_cpu_ms_per_episode": 1e3 * med["sim_cpu"],
            "recording_cpu_ms_per_episode": 1e3 * med["marginal_cpu"],
            "recording_over_simulation_cpu": med["ratio_marginal"],
            "recording_over_simulation_cpu_per_repeat": [run["ratio_marginal"] for run in runs],
            "fixed_cpu_ms_per_recording": 1e3 * med["fixed_cpu"],
            "whole_run_recording_over_simulation_cpu": med["ratio_run"],
            "whole_run_recording_over_simulation_wall": med["ratio_run_wall"],
            "kib_per_episode": med["size"] / 1024,
        }
        results.append(row)
        print(f"{policy:7s} {name:34s} {row['simulation_cpu_ms_per_episode']:7.3f} "
              f"{row['recording_cpu_ms_per_episode']:11.3f} {100 * med['ratio_marginal']:7.1f}% "
              f"{row['fixed_cpu_ms_per_recording']:8.1f} {100 * med['ratio_run']:9.1f}% {row['kib_per_episode']:7.1f}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        meta = {"machine": platform.machine(), "python": platform.python_version(), "cpus": os.cpu_count(),
                "command": "python scripts/bench_recording.py " + " ".join(argv if argv is not None else [])}
        args.json.write_text(json.dumps({"meta": meta, "rows": results}, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
