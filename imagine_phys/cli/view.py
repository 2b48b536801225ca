"""``imagine-phys view``: open a recording, natively with a display, else on the web viewer (127.0.0.1).

    imagine-phys view run.rrd

Planning, starting and stopping the viewer (by its PID) is :mod:`imagine_phys.viz.viewer`.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from imagine_phys.viz import viewer

HELP = "open a Rerun recording (native viewer, or the web viewer on 127.0.0.1 without a display)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``view``."""
    parser.add_argument("paths", nargs="+", type=Path, help=".rrd file(s) to open")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--web", action="store_true", help="serve the web viewer even where a display exists")
    mode.add_argument("--native", action="store_true", help="open the native viewer even without a display")
    parser.add_argument("--web-port", type=int, default=viewer.WEB_PORT, help="web viewer port (default: %(default)s)")
    parser.add_argument("--grpc-port", type=int, default=viewer.GRPC_PORT,
                        help="port of the server the web viewer reads the data from (default: %(default)s)")
    parser.add_argument("--dry-run", action="store_true", help="print the viewer command (and URL) without running it")


def run(args: argparse.Namespace) -> int:
    """``view`` from parsed arguments: blocks until the viewer exits (Ctrl-C stops a web server by its PID)."""
    web = True if args.web else (False if args.native else None)
    try:
        plan = viewer.plan_view(args.paths, web=web, web_port=args.web_port, grpc_port=args.grpc_port)
    except FileNotFoundError as err:
        return _fail(str(err), 2)
    if args.dry_run:
        print(" ".join(plan.command))
        if plan.url:
            print(plan.url)
        return 0
    if not plan.web:
        return viewer.start(plan, quiet=False).wait()
    ports = [args.web_port, args.grpc_port]
    busy = viewer.busy_ports(ports)
    if busy:
        return _fail(f"port {busy[0]} is in use; pick others with --web-port / --grpc-port", 2)

    def serving(proc: subprocess.Popen[bytes]) -> None:
        print(f"serving {', '.join(str(p) for p in args.paths)} (viewer pid {proc.pid}); open in a browser:")
        print(plan.url, flush=True)
        print("Ctrl-C to stop.", flush=True)

    try:
        return viewer.serve(plan, ports, on_serving=serving)
    except viewer.ViewerError as err:
        return _fail(str(err), 1)


def _fail(message: str, status: int) -> int:
    """One line on stderr, as the other commands' errors; returns ``status``."""
    print(f"imagine-phys view: {message}", file=sys.stderr)
    return status
