"""Does a run's learned reward generalise, or does it know its training states? Macro-F1 of the reward in a run's
checkpoint on the validation split its last update held out, and on other random splits of the same memory (which
overlap the states it trained on), with the share of positives predicted and labelled.

A reward that generalises scores about the same on every split; one that learned its training states by heart scores
far lower on the split it held out. The held-out split is exact when the checkpoint was written right after a reward
update (the episodes since the last update are printed)::

    python scripts/reward_split_probe.py --run RUN_DIR [--seeds 0,1,2] [--out probe.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from imagine_phys.reward.metrics import per_goal_f1
from imagine_phys.reward.trainer import split_recent
from imagine_phys.training.runner import load_trainer


def probe(run: Path, seeds: list[int]) -> dict[str, Any]:
    """Per split: macro-F1 over the known goals with a defined F1, positives labelled and predicted."""
    trainer = load_trainer(run)
    try:
        model, memory = trainer.reward_model, trainer.reward_memory
        goals = sorted(set(trainer.goals.known))
        held_out_seed = trainer.config.loop.seed + trainer.last_reward_update  # the seed of the last update's split
        splits = []
        for seed in [held_out_seed, *seeds]:
            _, val = split_recent(memory, trainer.config.reward_train, np.random.default_rng(seed))
            labels = memory.labels(goals, val)
            with torch.no_grad():
                predicted = (model.prob_all(memory.states[val], model.encode(goals)) > 0.5).cpu().numpy()
            f1 = per_goal_f1(predicted, labels)
            splits.append({"seed": seed, "held_out_by_last_update": seed == held_out_seed, "states": len(val),
                           "macro_f1": float(np.nanmean(f1)), "goals_with_f1": int((~np.isnan(f1)).sum()),
                           "labelled_positive": float(labels.mean()), "predicted_positive": float(predicted.mean())})
        return {"run": str(run), "episodes": trainer.episodes, "reward_updates": trainer.reward_updates,
                "episodes_since_last_update": trainer.episodes - trainer.last_reward_update,
                "memory_states": len(memory), "known_goals": len(goals), "or_net": trainer.config.reward_model.or_net,
                "splits": splits}
    finally:
        trainer.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="a run directory with a checkpoint")
    parser.add_argument("--seeds", default="0,1,2", help="seeds of the other random splits")
    parser.add_argument("--out", type=Path, default=None, help="also write the result as JSON")
    args = parser.parse_args()
    if not (args.run / "checkpoint.pt").is_file():
        parser.exit(2, f"reward_split_probe.py: {args.run} has no checkpoint.pt\n")
    torch.set_num_threads(1)
    result = probe(args.run, [int(s) for s in args.seeds.split(",") if s])
    print(f"{args.run}: {result['episodes']} episodes, {result['reward_updates']} reward updates (the last "
          f"{result['episodes_since_last_update']} episodes ago), {result['memory_states']} states in memory, "
          f"{result['known_goals']} known goals, OR net {result['or_net']}")
    print(f"{'split seed':>12}{'held out':>10}{'macro-F1':>10}{'labelled +':>12}{'predicted +':>13}")
    for split in result["splits"]:
        print(f"{split['seed']:>12}{'yes' if split['held_out_by_last_update'] else 'no':>10}"
              f"{split['macro_f1']:>10.3f}{split['labelled_positive']:>12.4f}{split['predicted_positive']:>13.4f}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
