"""The ``imagine-phys`` command line: one argparse subcommand per module, dispatched by :func:`main`.

Each subcommand module exposes ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``; add a row to
``SUBCOMMANDS`` to add a command. Modules are imported to build the parser, so they keep heavy imports (torch,
pymunk, rerun) inside ``run``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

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
    """Parse ``argv`` (default: the process arguments) and run the chosen subcommand; returns its exit status."""
    args = build_parser().parse_args(argv)
    return int(args.run(args))


if __name__ == "__main__":
    sys.exit(main())
