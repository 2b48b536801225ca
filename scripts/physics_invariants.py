"""Long random-action invariant check of the pymunk backend (PhysicsSim): the command line around
``imagine_phys.envs.physics_invariants.run`` (scenes, actions, staggered resets and the checks are described there).
Prints the figures and writes them as JSON; exits 1 when an invariant fails.

    python scripts/physics_invariants.py --steps 1000000
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from imagine_phys.envs.physics_invariants import run  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=100_000, help="env-steps in total, over all arenas")
    parser.add_argument("--arenas", type=int, default=256)
    parser.add_argument("--episode", type=int, default=50, help="steps between resets of an arena")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "physics_invariants.json")
    args = parser.parse_args(argv)
    figures = run(args.steps, args.arenas, args.episode, args.seed)
    rows = [(key, value) for key, value in figures.items() if key not in ("config", "max_penetration_by_pair")]
    rows += [(f"  penetration {key}", value) for key, value in figures["max_penetration_by_pair"].items()]
    for key, value in rows:
        print(f"{key:40s} {value:.6g}" if isinstance(value, float) else f"{key:40s} {value}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(figures, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0 if figures["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
