"""``imagine-phys record`` and ``imagine-phys view``: record episodes to a Rerun file, open a recording.

    imagine-phys record --env physics --goal "Grow any plant" --policy expert --episodes 3 --out run.rrd
    imagine-phys view run.rrd            # native viewer with a display, else the web viewer on 127.0.0.1

``record`` follows the subcommand contract of :mod:`imagine_phys.cli` (``HELP``, ``add_arguments``, ``run``);
``view`` has the same three as ``VIEW_HELP``, ``add_view_arguments``, ``run_view`` (and the module
:mod:`imagine_phys.viz.view_command` re-exports them under the contract names). ``record_main(argv)`` and
``view_main(argv)`` parse their own arguments. Heavy imports (gymnasium envs, rerun, torch) happen inside the
functions that need them, so building the parser stays cheap.

``record`` checks the goal, the policy and the output path before it writes anything, records into a temporary
file beside ``--out`` and renames it into place when complete: a failure leaves an existing file untouched.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from imagine_phys.cli_common import CliError, check_writable_dir

HELP = "record episodes of a policy to a Rerun .rrd file"
VIEW_HELP = "open a Rerun recording (native viewer, or the web viewer on 127.0.0.1 without a display)"
ENV_IDS = {"kinematic": "ImaginePhys/PlaygroundKinematic-v0", "physics": "ImaginePhys/PlaygroundPhysics-v0"}

#: ``act(obs (240,), goal) -> action (3,)`` for one env.
Actor = Callable[[Any, str], Any]


# ---------------------------------------------------------------------------------------------------- record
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

    if spec in ("expert", "random"):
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


def _make_parents(path: Path) -> list[Path]:
    """Create the missing folders above ``path``; returns them, deepest first (to remove them on failure)."""
    missing = [p for p in path.parents if not p.exists()]
    path.parent.mkdir(parents=True, exist_ok=True)
    return missing


def check(args: argparse.Namespace) -> None:
    """Everything ``record`` can refuse, checked before anything is written."""
    if args.episodes < 1:
        raise CliError(f"--episodes must be at least 1; got {args.episodes}")
    if args.every < 1:
        raise CliError(f"--every must be at least 1; got {args.every}")
    check_goal(args.goal)
    check_policy(args.policy)
    check_out(args.out)


def make_actor(spec: str, env: Any, seed: int) -> tuple[Actor, Any]:
    """The actor of ``--policy`` and, for a run directory trained with a learned reward, that reward model (shown
    as r_i and the OR output beside the oracle reward), else None."""
    import numpy as np

    if spec == "random":
        rng = np.random.default_rng(seed)
        return (lambda obs, goal: rng.uniform(-1.0, 1.0, size=3).astype(np.float32)), None
    if spec == "expert":
        from imagine_phys.expert import ScriptedExpert

        expert = ScriptedExpert()
        playground = env.unwrapped.playground
        return (lambda obs, goal: expert.act(playground)[0]), None
    check_policy(spec)
    from imagine_phys.training.runner import load_trainer

    trainer = load_trainer(spec)
    reward_model = trainer.reward_model if trainer.config.loop.reward != "oracle" else None
    trainer.close()  # its vector env; the networks stay usable
    return (lambda obs, goal: np.asarray(trainer.policy(np.asarray(obs, np.float32)[None], [goal]))[0]), reward_model


def record(args: argparse.Namespace) -> dict[str, Any]:
    """Run and record the episodes; returns a summary (path, episodes, steps, descriptions of the last one).

    The file is written beside ``args.out`` under a temporary name and renamed to it once complete.
    """
    import gymnasium as gym

    import imagine_phys  # noqa: F401  (registers the envs)
    from imagine_phys.viz.learned import reward_model_scorer
    from imagine_phys.viz.wrappers import RecordEpisodes

    check(args)
    out = Path(args.out)
    env = gym.make(ENV_IDS[args.env])
    try:
        actor, reward_model = make_actor(args.policy, env, args.seed)
    except BaseException:
        env.close()
        raise
    scorer = reward_model_scorer(reward_model) if reward_model is not None else None
    tmp = out.with_name(f".{out.stem}.{uuid.uuid4().hex[:8]}.tmp.rrd")
    steps, info, wrapped, made = 0, {}, None, _make_parents(out)
    try:
        wrapped = RecordEpisodes(env, tmp, every=args.every, draw_physics=not args.no_physics_draw, scorer=scorer)
        for episode in range(args.episodes):
            obs, _ = wrapped.reset(seed=args.seed if episode == 0 else None, options={"goal": args.goal})
            done = False
            while not done:
                obs, _, terminated, truncated, info = wrapped.step(actor(obs, args.goal))
                done, steps = terminated or truncated, steps + 1
        wrapped.close()  # sends everything and closes the file (and the env)
        os.replace(tmp, out)
        made = []
    finally:
        (wrapped or env).close()  # no-op when already closed
        tmp.unlink(missing_ok=True)
        for folder in made:  # only where the recording failed: leave no trace of it
            folder.rmdir()
    return {"path": str(out), "episodes": args.episodes, "steps": steps,
            "descriptions": info.get("descriptions", {})}


def run(args: argparse.Namespace) -> int:
    """``record`` from parsed arguments."""
    from grammar.goals import GoalError
    from imagine_phys.training.run_dir import RunDirError

    try:
        summary = record(args)
    except (GoalError, RunDirError) as err:
        raise CliError(str(err)) from None
    said = summary["descriptions"]
    goals = ", ".join(said.get("train", []) + said.get("test", [])) or "nothing"
    print(f"recorded {summary['episodes']} episode(s), {summary['steps']} steps, to {summary['path']}")
    print(f"last episode, the social partner said: {goals}")
    print(f"open it with: imagine-phys view {summary['path']}")
    return 0


def record_main(argv: Sequence[str] | None = None) -> int:
    """``imagine-phys record`` with its own parser."""
    parser = argparse.ArgumentParser(prog="imagine-phys record", description=HELP)
    add_arguments(parser)
    try:
        return run(parser.parse_args(argv))
    except CliError as err:
        print(f"imagine-phys record: {err}", file=sys.stderr)
        return 2


# ---------------------------------------------------------------------------------------------------- view
def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``view``."""
    from imagine_phys.viz import viewer

    parser.add_argument("paths", nargs="+", type=Path, help=".rrd file(s) to open")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--web", action="store_true", help="serve the web viewer even where a display exists")
    mode.add_argument("--native", action="store_true", help="open the native viewer even without a display")
    parser.add_argument("--web-port", type=int, default=viewer.WEB_PORT, help="web viewer port (default: %(default)s)")
    parser.add_argument("--grpc-port", type=int, default=viewer.GRPC_PORT,
                        help="port of the server the web viewer reads the data from (default: %(default)s)")
    parser.add_argument("--dry-run", action="store_true", help="print the viewer command (and URL) without running it")


def run_view(args: argparse.Namespace) -> int:
    """``view`` from parsed arguments: blocks until the viewer exits (Ctrl-C stops a web server by its PID)."""
    from imagine_phys.viz import viewer

    web = True if args.web else (False if args.native else None)
    try:
        plan = viewer.plan_view(args.paths, web=web, web_port=args.web_port, grpc_port=args.grpc_port)
    except FileNotFoundError as err:
        print(f"imagine-phys view: {err}", file=sys.stderr)
        return 2
    if args.dry_run:
        print(" ".join(plan.command))
        if plan.url:
            print(plan.url)
        return 0
    if not plan.web:
        return viewer.start(plan, quiet=False).wait()
    for port in (args.web_port, args.grpc_port):
        if viewer.port_open(port):
            print(f"imagine-phys view: port {port} is in use; pick others with --web-port / --grpc-port",
                  file=sys.stderr)
            return 2
    proc = viewer.start(plan)
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a `kill` of this command stops the server too
    try:
        if not viewer.wait_until_serving(proc, [args.web_port, args.grpc_port]):
            print(f"imagine-phys view: the web viewer did not start (exit status {proc.poll()})", file=sys.stderr)
            return 1
        print(f"serving {', '.join(str(p) for p in args.paths)} (viewer pid {proc.pid}); open in a browser:")
        print(plan.url, flush=True)
        print("Ctrl-C to stop.", flush=True)
        return proc.wait() or 0
    except KeyboardInterrupt:
        return 0
    finally:
        viewer.stop(proc)
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum: int, frame: Any) -> None:
    """SIGTERM handler: unwind like Ctrl-C so the viewer server is stopped by its PID."""
    raise KeyboardInterrupt


def view_main(argv: Sequence[str] | None = None) -> int:
    """``imagine-phys view`` with its own parser."""
    parser = argparse.ArgumentParser(prog="imagine-phys view", description=VIEW_HELP)
    add_view_arguments(parser)
    return run_view(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(record_main())
