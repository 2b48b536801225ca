"""``imagine-phys train``: train an IMAGINE agent into a run directory (resumable)."""

from __future__ import annotations

import argparse
import json
import logging
import sys

from imagine_phys.training.config import IMAGINATION_METHODS

HELP = "Train an IMAGINE agent (HER-DDPG, learned reward, goal imagination) on a Playground backend."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", choices=("kinematic", "physics"), default="kinematic", help="Playground backend")
    parser.add_argument("--preset", choices=("quick", "paper"), default="quick",
                        help="quick: learns visibly in minutes; paper: the original's hyper-parameters")
    parser.add_argument("--imagination", choices=IMAGINATION_METHODS, default=None,
                        help="goal imagination heuristic (default: the preset's, cgh)")
    parser.add_argument("--imagination-from-epoch", type=int, default=None, help="imagination onset epoch")
    parser.add_argument("--reward", choices=("learned", "oracle"), default=None, help="learned reward or oracle")
    parser.add_argument("--architecture", choices=("ma", "fa"), default=None, help="policy architecture")
    parser.add_argument("--epochs", type=int, default=None, help="number of epochs (default: the preset's)")
    parser.add_argument("--episodes-per-epoch", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--bf16", action="store_true",
                        help="bfloat16 autocast for policy/critic/reward calls (CPU AMX or GPU; ~1.6x faster here)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    parser.add_argument("--out", default=None, help="run directory (default: runs/<env>-<preset>-s<seed>)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    parser.add_argument("--record", default=None, metavar="PATH.rrd",
                        help="also record training to a Rerun file (metrics, attention, t-SNE, sampled episodes)")
    parser.add_argument("--record-every", type=int, default=5, help="epochs between recorded sample episodes")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (logs only)")


def run(args: argparse.Namespace) -> int:
    import torch

    from imagine_phys.training.config import PRESETS
    from imagine_phys.training.run_dir import RunDirError
    from imagine_phys.training.runner import train

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.threads:
        torch.set_num_threads(args.threads)
    overrides = {k: v for k, v in {
        "backend": args.env, "imagination": args.imagination, "imagination_from_epoch": args.imagination_from_epoch,
        "reward": args.reward, "architecture": args.architecture, "epochs": args.epochs,
        "episodes_per_epoch": args.episodes_per_epoch, "seed": args.seed, "device": args.device,
    }.items() if v is not None}
    try:
        config = PRESETS[args.preset].with_overrides(**overrides)
    except ValueError as err:
        print(f"imagine-phys train: {err}", file=sys.stderr)
        return 2
    if args.bf16:
        from dataclasses import replace

        config = replace(config, ddpg=replace(config.ddpg, bf16=True),
                         reward_model=replace(config.reward_model, bf16=True))
    out = args.out or f"runs/{args.env}-{args.preset}-s{args.seed}"
    try:
        if args.record:
            from imagine_phys.viz.trainer_hooks import epoch_callback
            from imagine_phys.viz.training import TrainingRecorder

            with TrainingRecorder(args.record, every=args.record_every) as recorder:
                rows = train(config, out, resume=args.resume, show_progress=not args.no_progress,
                             on_epoch=epoch_callback(recorder))
        else:
            rows = train(config, out, resume=args.resume, show_progress=not args.no_progress)
    except RunDirError as err:
        print(f"imagine-phys train: {err}", file=sys.stderr)
        return 2
    last = rows[-1] if rows else {}
    summary = {k: last.get(k) for k in ("epoch", "episodes", "sr_train", "sr_test", "reward_f1") if k in last}
    print(json.dumps({"run_dir": out, **summary}))
    return 0
