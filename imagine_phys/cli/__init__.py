"""The ``imagine-phys`` command line: one thin module of this package per subcommand, dispatched by :func:`main`.

Each command module (``imagine_phys.cli.<command>``) exposes ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int``: it turns flags into calls of the library (``training``, ``experiments``, ``viz``) and prints
the result; the work itself lives in the library. Add a command by adding its module and its name in
``SUBCOMMANDS``. Modules are imported to build the parser, so they keep heavy imports (torch, pymunk, rerun,
matplotlib) inside ``run``: ``imagine-phys --help`` stays fast. Shared pieces: :mod:`.common` (the one-line error,
strict JSON), :mod:`.flags` (flags from config dataclasses), :mod:`.script_args` (helpers of the scripts).

argparse, not tyro (dropped from the dependencies): the command lines are a public interface that tyro would not
reproduce as it is: ``--env`` for ``LoopConfig.backend``, flags whose absence means "the preset's" (and lets
``--resume`` tell a contradicting flag from a missing one, which a dataclass default cannot), positional run
directories, mutually exclusive ``--web``/``--native``, and errors as one line with exit 2 rather than tyro's
formatted panels. tyro also costs ~57 ms of imports against ~2 ms for argparse on every ``--help``. What tyro
would give, flags derived from config dataclasses, :mod:`.flags` does with argparse: type → type/choices, field
docstring → help, for ``train``'s :class:`~imagine_phys.training.loop_config.LoopConfig` fields (torch-free, so
the parser stays light) and for the scripts' configs.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from imagine_phys.cli.common import CliError

#: Subcommand name → the module implementing it (``tests/test_cli_package.py`` checks these are all there are).
SUBCOMMANDS: dict[str, str] = {
    name: f"imagine_phys.cli.{name}" for name in ("language", "train", "eval", "record", "view", "sweep")
}

__all__ = ["SUBCOMMANDS", "CliError", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per entry of ``SUBCOMMANDS``."""
    parser = argparse.ArgumentParser(prog="imagine-phys", description="IMAGINE agents on a physics Playground.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module_name in SUBCOMMANDS.items():
        module = importlib.import_module(module_name)
        sub = subparsers.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(sub)
        sub.set_defaults(run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (default: the process arguments) and run the chosen subcommand; returns its exit status.

    A :class:`CliError` is one line on stderr and exit 2; Ctrl-C is exit 130; a closed stdout (``| head``) ends
    the command quietly.
    """
    args = build_parser().parse_args(argv)
    try:
        status = int(args.run(args))
        sys.stdout.flush()  # inside the try: a reader that went away is a BrokenPipeError here, not at exit
        return status
    except CliError as err:
        print(f"imagine-phys {args.command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"imagine-phys {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so the interpreter's own flush at exit does not fail again
        return 141

