"""Print and plot a run's learning curve per predicate (and per generalization type) from its metrics.

    python scripts/learning_curve.py runs/quick-long            # table + runs/quick-long/learning_curves.png
    python scripts/learning_curve.py runs/quick-long --json out.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from imagine_phys.training.plots import CURVES_FILE, plot_learning_curves
from imagine_phys.training.run_dir import RunDir

COLUMNS = ("epoch", "episodes", "seconds", "sr_go", "sr_grasp", "sr_grow", "sr_train", "sr_test", "reward_f1",
           "known_train", "imagined_test")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--json", type=Path, default=None, help="also write the rows as JSON here")
    args = parser.parse_args()
    rows = RunDir(args.run_dir).read_metrics()
    if not rows:
        raise SystemExit(f"{args.run_dir} has no metrics yet")
    print(" ".join(f"{c:>13}" for c in COLUMNS))
    elapsed = 0.0
    for row in rows:
        elapsed += row["seconds"]
        values = {**row, "seconds": elapsed}
        print(" ".join(f"{values.get(c, float('nan')):>13.3f}" if isinstance(values.get(c), float)
                       else f"{values.get(c, ''):>13}" for c in COLUMNS))
    figure = plot_learning_curves(rows, args.run_dir / CURVES_FILE)
    print(f"figure: {figure}")
    if args.json:
        args.json.write_text(json.dumps([{c: r.get(c) for c in COLUMNS} for r in rows], indent=1))


if __name__ == "__main__":
    main()
