"""The ``imagine-phys`` command line: one argparse subcommand per module, dispatched by :func:`main`.

Each subcommand module exposes ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``; add a row to
``SUBCOMMANDS`` to add a command. Modules are imported to build the parser, so they keep heavy imports (torch,
pymunk, rerun) inside ``run``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from imagine_phys.cli_common import CliError

#: Subcommand name → module implementing it .
SUBCOMMANDS: dict[str, str] = {
    "language": "imagine_phys.language_cli",
    "train": "imagine_phys.train_cli",
    "eval": "imagine_phys.eval_cli",
    "record": "imagine_phys.record_cli",
    "view": "imagine_phys.viz.view_command",
    "sweep": "imagine_phys.sweep_cli",
}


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


if __name__ == "__main__":
    sys.exit(main())
