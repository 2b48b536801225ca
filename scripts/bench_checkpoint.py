"""Size, write and load time of a ``paper`` checkpoint with a full replay ring and a full reward memory.

Builds the Trainer of the ``paper`` preset, then fills its memories without training: kinematic episodes under
random actions (50k of them, enough to fill the reward memory's 50,000 states; the replay keeps the last 20,000),
each indexed under the social partner's train descriptions plus ``--imagined-per-episode`` goals drawn from a pool
of ``--imagined-goals`` names (what CGH's imagined goals add to the index). Saves the checkpoint ``--repeats``
times through ``RunDir.save_checkpoint`` (``state_dict`` included in the write time), loads it back, checks that
the memories come back bit for bit (hashes), and compares the write time with the ``paper`` epoch time of
``docs/results/bench_training_fp32.json``. The first checkpoint format (numpy arrays pickled by ``torch.save``) is
estimated from ``--old-sample`` episodes, to keep memory low::

    python scripts/bench_checkpoint.py [--repeats 3] [--dir runs/bench_checkpoint]
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import resource
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from imagine_phys.agent.replay import EpisodeReplay
from imagine_phys.training.config import PRESETS
from imagine_phys.training.evaluation import make_vector_env
from imagine_phys.training.loop import Trainer
from imagine_phys.training.run_dir import RunDir

STEPS = 50
EPOCH_FILE = Path("docs/results/bench_training_fp32.json")
TARGET_EPOCH_FRACTION = 0.05
TARGET_BYTES = 2e9


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (MB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def fill(trainer: Trainer, episodes: int, arenas: int, imagined_per_episode: int, imagined_goals: int,
         seed: int) -> None:
    """Insert ``episodes`` random-action kinematic episodes into the trainer's replay, reward and goal memories."""
    rng = np.random.default_rng(seed)
    pool = [f"imagined goal {k}" for k in range(imagined_goals)]
    env = make_vector_env("kinematic", arenas)
    obs_buf = np.empty((arenas, STEPS + 1, trainer.replay.config.obs_dim), dtype=np.float32)
    allowed = trainer.config.loop.predicates
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes // arenas):
        actions = rng.uniform(-1, 1, size=(arenas, STEPS, 3)).astype(np.float32)
        obs_buf[:, 0] = obs
        for t in range(STEPS):
            obs, _, _, _, info = env.step(actions[:, t])
            obs_buf[:, t + 1] = info["final_obs"] if t == STEPS - 1 else obs
        said = [[g for g in d["train"] if g.split(" ", 1)[0] in allowed] for d in info["descriptions"]]
        for episode_said in said:
            trainer.goals.observe(episode_said, trainer.episodes)
        trainer.reward_memory.add(obs_buf[:, -1], said)
        picks = rng.integers(0, imagined_goals, size=(arenas, imagined_per_episode))
        trainer.replay.add_episodes(obs_buf, actions, [s + [pool[k] for k in row] for s, row in zip(said, picks,
                                                                                                       strict=True)])
        trainer.episodes += arenas
    env.close()


def memory_hash(trainer: Trainer) -> str:
    """One digest of every replay and reward-memory array (to check a load without holding a second copy)."""
    digest = hashlib.blake2b(digest_size=16)
    for array in (trainer.replay.obs, trainer.replay.actions, trainer.replay._episode_at, trainer.reward_memory.states,
                  trainer.reward_memory._said):
        digest.update(np.ascontiguousarray(array).data)
    digest.update(repr([trainer.replay.goals_of(int(e)) for e in trainer.replay.stored_episode_ids()]).encode())
    return digest.hexdigest()


def old_replay_state(replay: EpisodeReplay, slots: np.ndarray) -> dict[str, Any]:
    """The first format's replay state for ``slots`` (numpy arrays, which ``torch.save`` pickles)."""
    return {
        "config": replay.config, "inserted": replay.episodes_inserted, "slots": slots,
        "obs": replay.obs[slots].copy(), "actions": replay.actions[slots].copy(),
        "episode_at": replay._episode_at[slots].copy(),
        "slot_goals": [list(replay._slot_goals[s]) for s in slots], "goal_names": list(replay.goal_names),
    }


def serialised(state: Any) -> tuple[int, float]:
    """(bytes, seconds) of ``torch.save`` into memory."""
    buffer = io.BytesIO()
    start = time.perf_counter()
    torch.save(state, buffer)
    return buffer.tell(), time.perf_counter() - start


def old_format_estimate(trainer: Trainer, sample: int) -> dict[str, float]:
    """Size and in-memory serialisation time of the first format, the replay part extrapolated from ``sample``."""
    replay = trainer.replay
    used = np.flatnonzero(replay._episode_at >= 0)
    part_bytes, part_seconds = serialised(old_replay_state(replay, used[-sample:]))
    scale = len(used) / sample
    memory_bytes, memory_seconds = serialised(trainer.reward_memory)  # pickled whole, as before
    rest = {k: v for k, v in trainer.state_dict().items() if k not in ("replay", "reward_memory")}
    rest_bytes, rest_seconds = serialised(rest)
    return {
        "bytes": part_bytes * scale + memory_bytes + rest_bytes,
        "serialise_seconds": part_seconds * scale + memory_seconds + rest_seconds,
        "replay_bytes_per_episode": part_bytes / sample,
        "sample_episodes": sample,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--arenas", type=int, default=500)
    parser.add_argument("--imagined-per-episode", type=int, default=8)
    parser.add_argument("--imagined-goals", type=int, default=1000)
    parser.add_argument("--old-sample", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dir", type=Path, default=Path("runs/bench_checkpoint"))
    parser.add_argument("--out", type=Path, default=Path("docs/results/bench_checkpoint.json"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = PRESETS["paper"]
    trainer = Trainer(config)
    episodes = max(config.replay.capacity_episodes, trainer.reward_memory.capacity)
    start = time.perf_counter()
    fill(trainer, episodes, args.arenas, args.imagined_per_episode, args.imagined_goals, args.seed)
    fill_seconds = time.perf_counter() - start
    rss_after_fill = peak_rss_mb()
    before = memory_hash(trainer)
    packed = trainer.replay.state_dict()["obs"]
    dynamic_columns = int(packed["dynamic_columns"].numel())
    verbatim_episodes = int(packed["verbatim"].numel())
    del packed

    shutil.rmtree(args.dir, ignore_errors=True)
    run = RunDir(args.dir)
    writes, loads = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        run.save_checkpoint(trainer.state_dict())
        writes.append(time.perf_counter() - start)
        start = time.perf_counter()
        trainer.load_state_dict(run.load_checkpoint())
        loads.append(time.perf_counter() - start)
    size = run.checkpoint_path.stat().st_size
    exact = memory_hash(trainer) == before
    rss_after_saves = peak_rss_mb()
    components = {k: serialised(v)[0] for k, v in trainer.state_dict().items()}
    old = old_format_estimate(trainer, args.old_sample)
    shutil.rmtree(args.dir, ignore_errors=True)

    epoch = json.loads(EPOCH_FILE.read_text())
    epoch_seconds = epoch["epoch_minutes_extrapolated"] * 60
    write = float(np.median(writes))
    result = {
        "preset": "paper",
        "replay_episodes": len(trainer.replay),
        "reward_memory_states": len(trainer.reward_memory),
        "known_goals": len(trainer.goals.known),
        "replay_goals": len(trainer.replay.goal_names),
        "imagined_per_episode": args.imagined_per_episode,
        "fill_seconds": fill_seconds,
        "file_mb": size / 1e6,
        "write_seconds": writes,
        "load_seconds": loads,
        "round_trip_exact": exact,
        "dynamic_columns_of_o_t": dynamic_columns,
        "episodes_stored_verbatim": verbatim_episodes,
        "component_mb": {k: v / 1e6 for k, v in components.items()},
        "old_format_estimate": {
            "file_mb": old["bytes"] / 1e6, "serialise_seconds": old["serialise_seconds"],
            "replay_kb_per_episode": old["replay_bytes_per_episode"] / 1e3, "sample_episodes": old["sample_episodes"],
        },
        "epoch_seconds": epoch_seconds,
        "epoch_source": str(EPOCH_FILE),
        "write_fraction_of_epoch": write / epoch_seconds,
        "meets_targets": bool(write <= TARGET_EPOCH_FRACTION * epoch_seconds and size <= TARGET_BYTES),
        "peak_rss_mb": {"after_fill": rss_after_fill, "after_saves_and_loads": rss_after_saves,
                        "after_old_estimate": peak_rss_mb()},
        "load_average": os.getloadavg(),
    }
    trainer.close()
    print(f"paper checkpoint: {result['replay_episodes']} replay episodes, {result['reward_memory_states']} reward "
          f"states, {result['replay_goals']} indexed goals; round trip exact: {exact}")
    print(f"{'format':<22}{'file MB':>10}{'write s':>10}{'load s':>10}")
    print(f"{'compact (median)':<22}{size / 1e6:>10.1f}{write:>10.2f}{float(np.median(loads)):>10.2f}")
    print(f"{'first (estimated)':<22}{old['bytes'] / 1e6:>10.1f}{old['serialise_seconds']:>10.2f}{'':>10}"
          "   (write: torch.save into memory only)")
    print(f"write = {100 * result['write_fraction_of_epoch']:.2f}% of a paper epoch ({epoch_seconds / 60:.1f} min, "
          f"{EPOCH_FILE}); targets ≤ 5% and ≤ 2 GB met: {result['meets_targets']}")
    print("components (MB): " + ", ".join(f"{k} {v:.2f}" for k, v in result["component_mb"].items() if v >= 0.01))
    print("peak RSS (MB): " + ", ".join(f"{k} {v:.0f}" for k, v in result["peak_rss_mb"].items()))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
