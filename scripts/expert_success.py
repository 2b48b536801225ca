"""Success rate of the scripted expert on random (goal, scene) pairs from G_A, per predicate; prints and writes JSON.

    python scripts/expert_success.py --env kinematic --pairs 2000
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import imagine_phys  # noqa: F401  (registers the envs)
from grammar.goals import achievable_goals
from imagine_phys.envs.registry import ENVS
from imagine_phys.expert import ScriptedExpert

ENV_IDS = {entry.backend: entry.id for entry in ENVS}


def run(env_name: str, pairs: int, seed: int, noise: float) -> dict:
    """Run ``pairs`` episodes at once (one arena each) and score each goal on the final state's descriptions."""
    rng = np.random.default_rng(seed)
    goals = [str(g) for g in achievable_goals()]
    chosen = [goals[i] for i in rng.integers(0, len(goals), size=pairs)]
    env = gym.make_vec(ENV_IDS[env_name], num_envs=pairs)
    expert = ScriptedExpert(noise=noise)
    env.reset(seed=seed, options={"goals": chosen})
    playground = env.unwrapped.playground
    first_success = np.full(pairs, -1)
    start = time.perf_counter()
    info: dict = {}
    for t in range(1, env.unwrapped.max_episode_steps + 1):
        _, reward, _, truncated, info = env.step(expert.act(playground, rng))
        first_success[(reward > 0) & (first_success < 0)] = t
        if truncated.all():
            break
    elapsed = time.perf_counter() - start
    said = [d["train"] + d["test"] for d in info["descriptions"]]
    success = np.array([g in s for g, s in zip(chosen, said, strict=True)])
    result: dict = {"env": ENV_IDS[env_name], "pairs": pairs, "seed": seed, "noise": noise, "seconds": elapsed,
                    "predicates": {}}
    predicates = np.array([g.split()[0] for g in chosen])
    for predicate in ("Go", "Grasp", "Grow"):
        mask = predicates == predicate
        reached = first_success[mask & success]
        result["predicates"][predicate] = {
            "pairs": int(mask.sum()), "success": float(success[mask].mean()) if mask.any() else None,
            "mean_steps_to_success": float(reached.mean()) if reached.size else None,
        }
    result["overall"] = float(success.mean())
    result["failures"] = sorted({g for g, ok in zip(chosen, success, strict=True) if not ok})
    env.close()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", choices=sorted(ENV_IDS), default="kinematic")
    parser.add_argument("--pairs", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise", type=float, default=0.0)
    parser.add_argument("--out", type=Path, default=None,
                        help="JSON path (default docs/results/expert_success_<env>.json)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO)
    result = run(args.env, args.pairs, args.seed, args.noise)
    print(f"{'predicate':10s} {'pairs':>6s} {'success':>8s} {'steps':>6s}")
    for predicate, row in result["predicates"].items():
        steps = row["mean_steps_to_success"]
        shown = "-" if steps is None else f"{steps:.1f}"
        print(f"{predicate:10s} {row['pairs']:6d} {row['success']:8.2%} {shown:>6s}")
    print(f"{'all':10s} {result['pairs']:6d} {result['overall']:8.2%}   ({result['seconds']:.2f} s)")
    if result["failures"]:
        print("failed goals:", ", ".join(result["failures"]))
    out = args.out or Path("docs/results") / f"expert_success_{args.env}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
