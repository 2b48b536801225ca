"""``imagine-phys eval RUN_DIR``: success rates of a trained agent on train and test goals.

The measures are :mod:`imagine_phys.training.evaluation`'s; ``--record`` adds a few greedy episodes recorded by
:func:`imagine_phys.viz.recording.record_episodes`.
"""

from __future__ import annotations

import argparse

from imagine_phys.cli.common import CliError, dumps
from imagine_phys.cli.record import check_out, print_summary
from imagine_phys.envs.registry import BackendName

HELP = "Evaluate a trained agent: SR on train goals, test goals and per generalization type."
#: What ``--record`` records: this many episodes of the agent pursuing this goal (seeded 0, as ``record``'s default).
RECORDED_EPISODES = 3
RECORDED_GOAL = "Grow any plant"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``eval``."""
    parser.add_argument("run_dir", help="a run directory written by `imagine-phys train`")
    parser.add_argument("--env", choices=tuple(name.value for name in BackendName), default=None,
                        help="backend to evaluate on (default: the one it was trained on)")
    parser.add_argument("--episodes-per-goal", type=int, default=10)
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--adaptation", action="store_true",
                        help="also measure water vs food on Grow-plant test goals (behavioural adaptation)")
    parser.add_argument("--record", default=None, metavar="PATH.rrd",
                        help="also record a few greedy episodes of the agent to a Rerun file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    """``eval`` from parsed arguments: the report as text or one JSON line."""
    from grammar.split import TYPE_NAMES
    from imagine_phys.training.evaluation import evaluate, grow_plant_adaptation
    from imagine_phys.training.run_dir import RunDirError
    from imagine_phys.training.runner import load_trainer

    if args.episodes_per_goal < 1:
        raise CliError(f"--episodes-per-goal must be at least 1; got {args.episodes_per_goal}")
    if args.record:
        check_out(args.record)
    try:
        trainer = load_trainer(args.run_dir, args.device)
    except RunDirError as err:
        raise CliError(str(err)) from None
    backend = args.env or trainer.config.loop.backend
    result = evaluate(trainer.policy, backend, episodes_per_goal=args.episodes_per_goal, seed=args.seed)
    # epoch: epochs completed, as in metrics.jsonl and train's JSON
    report = {"run_dir": args.run_dir, "env": backend, "epoch": trainer.epoch, **result.to_json()}
    if args.adaptation:
        report["adaptation"] = grow_plant_adaptation(trainer.policy, backend, seed=args.seed)
    trainer.close()
    if args.record:
        from imagine_phys.viz.recording import record_episodes

        print_summary(record_episodes(backend, RECORDED_GOAL, args.run_dir, args.record, episodes=RECORDED_EPISODES))
    if args.json:
        print(dumps(report))
        return 0
    print(f"{args.run_dir} (epoch {trainer.epoch}) on {backend}, {args.episodes_per_goal} episodes per goal")
    print(f"  SR train {report['sr_train']:.3f}   SR test {report['sr_test']:.3f}")
    for p, v in report["sr_by_predicate"].items():
        print(f"  train {p:<6} {v:.3f}")
    for t in TYPE_NAMES:
        print(f"  test {t} {report['sr_by_type'][t]:.3f}")
    if args.adaptation:
        a = report["adaptation"]
        print(f"  Grow-plant test goals: water touched {a['water']:.2f}, food touched {a['food']:.2f}")
    return 0
