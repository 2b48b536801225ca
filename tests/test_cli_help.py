"""Building the ``imagine-phys`` parser stays light (no torch, pymunk, rerun, matplotlib), and a closed stdout
ends a command quietly."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "pymunk", "rerun", "matplotlib")


def test_building_the_parser_imports_no_heavy_library() -> None:
    code = ("import sys; from imagine_phys.cli import build_parser; build_parser(); "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == ""


def test_help_of_every_subcommand_imports_no_heavy_library() -> None:
    code = ("import sys\nfrom imagine_phys.cli import SUBCOMMANDS, main\n"
            "for name in SUBCOMMANDS:\n"
            "    try:\n        main([name, '--help'])\n    except SystemExit:\n        pass\n"
            f"print('LOADED', ','.join(m for m in {HEAVY!r} if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert done.stdout.strip().splitlines()[-1] == "LOADED"


def test_a_reader_that_goes_away_gets_no_traceback() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "imagine_phys.cli", "language", "--json"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # like `| head -c0`: every write now fails with EPIPE
    err = proc.stderr.read().decode()
    assert proc.wait() == 141
    assert "Traceback" not in err and "BrokenPipeError" not in err
