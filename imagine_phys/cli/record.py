"""``imagine-phys record``: record episodes of a policy to a Rerun file.

    imagine-phys record --env physics --goal "Grow any plant" --policy expert --episodes 3 --out run.rrd

The flags are checked (goal, policy, output path) before anything is written; the recording itself is
:func:`imagine_phys.viz.recording.record_episodes`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from imagine_phys.cli.common import CliError, check_writable_dir
from imagine_phys.viz.recording import BUILTIN_POLICIES, ENV_IDS, RecordingSummary

HELP = "record episodes of a policy to a Rerun .rrd file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``record``."""
    parser.add_argument("--env", choices=sorted(ENV_IDS), default="physics", help="backend (default: physics)")
    parser.add_argument("--goal", default="Grow any plant", help="goal of every episode (default: %(default)s)")
    parser.add_argument("--policy", default="expert",
                        help="'expert' (scripted), 'random', or a training run directory (default: expert)")
    parser.add_argument("--episodes", type=int, default=1, help="episodes to record (default: 1)")
    parser.add_argument("--out", type=Path, default=Path("run.rrd"), help="the .rrd file (default: run.rrd)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first reset (default: 0)")
    parser.add_argument("--every", type=int, default=1, help="record every K-th episode (default: 1)")
    parser.add_argument("--no-physics-draw", action="store_true",
                        help="physics backend: skip the debug-draw layer of what the pymunk Space holds")


def run(args: argparse.Namespace) -> int:
    """``record`` from parsed arguments."""
    from grammar.goals import GoalError
    from imagine_phys.training.run_dir import RunDirError
    from imagine_phys.viz.recording import record_episodes

    check(args)
    try:
        summary = record_episodes(args.env, args.goal, args.policy, args.out, episodes=args.episodes, seed=args.seed,
                                  every=args.every, draw_physics=not args.no_physics_draw)
    except (GoalError, RunDirError) as err:
        raise CliError(str(err)) from None
    print_summary(summary)
    return 0


def print_summary(summary: RecordingSummary) -> None:
    """What was recorded, what the social partner said last, and how to open it."""
    said = summary.descriptions
    goals = ", ".join(said.get("train", []) + said.get("test", [])) or "nothing"
    print(f"recorded {summary.episodes} episode(s), {summary.steps} steps, to {summary.path}")
    print(f"last episode, the social partner said: {goals}")
    print(f"open it with: imagine-phys view {summary.path}")


def check(args: argparse.Namespace) -> None:
    """Everything ``record`` can refuse, checked before anything is written."""
    if args.episodes < 1:
        raise CliError(f"--episodes must be at least 1; got {args.episodes}")
    if args.every < 1:
        raise CliError(f"--every must be at least 1; got {args.every}")
    check_goal(args.goal)
    check_policy(args.policy)
    check_out(args.out)


def check_goal(goal: str) -> None:
    """Refuse a goal outside the grammar, naming the unknown word and the words allowed there."""
    from grammar.goals import GoalError, parse

    try:
        parse(goal)
    except GoalError as err:
        raise CliError(f"--goal: {err}") from None


def check_policy(spec: str) -> None:
    """Refuse a ``--policy`` that is not expert, random, or a run directory with a checkpoint."""
    from imagine_phys.training.run_dir import CHECKPOINT_FILE, CONFIG_FILE

    if spec in BUILTIN_POLICIES:
        return
    run_dir = Path(spec)
    if not (run_dir / CONFIG_FILE).is_file():
        raise CliError(f"--policy must be 'expert', 'random' or a training run directory; {spec!r} is none of these")
    if not (run_dir / CHECKPOINT_FILE).is_file():
        raise CliError(f"--policy {spec}: the run has no {CHECKPOINT_FILE} yet (no epoch of it has completed)")


def check_out(path: str | Path) -> None:
    """Refuse an output path that is not a ``.rrd`` file under a writable directory (missing folders are made)."""
    path = Path(path)
    if path.is_dir():
        raise CliError(f"--out {path} is a directory; give a file name ending in .rrd")
    if path.suffix != ".rrd":
        raise CliError(f"--out {path}: a Rerun recording ends in .rrd")
    check_writable_dir(path.parent, "--out")
