"""The paper's tables and figures from run directories: architecture (MA vs FA), imagination conditions,
goal-discovery curves, behavioural adaptation, t-SNE of goal embeddings. Writes one Markdown + JSON (+ figures)
per table into --out and an index.md; every table runs on whatever runs exist (mean ± std over seeds, Welch tests).

    python scripts/paper_tables.py runs/sweeps/quick_imagination --out docs/results/paper_tables
    python scripts/paper_tables.py runs/ --tables architecture --probe-reward --where loop.backend=kinematic

RUN paths are run directories or folders searched for them. Conditions are the sweep's (``sweep_trial.json``)
unless --by-config, which labels runs from the config keys each table is about. The logic lives in
``imagine_phys.experiments.paper``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from imagine_phys.experiments import paper, probes
from imagine_phys.experiments.runs import RunRecord, find_runs

TABLES = ("architecture", "imagination", "discovery", "adaptation", "tsne")


def keep(run: RunRecord, where: list[str]) -> bool:
    for clause in where:
        key, _, value = clause.partition("=")
        if str(run.value(key)) != value:
            return False
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run directories or folders holding them")
    parser.add_argument("--out", type=Path, default=Path("docs/results/paper_tables"))
    parser.add_argument("--tables", default=",".join(TABLES), help=f"comma-separated subset of {','.join(TABLES)}")
    parser.add_argument("--where", action="append", default=[], metavar="KEY=VALUE",
                        help="keep runs whose config value matches, e.g. loop.backend=kinematic (repeatable)")
    parser.add_argument("--by-config", action="store_true", help="ignore sweep conditions; label from configs")
    parser.add_argument("--probe-reward", action="store_true",
                        help="architecture table: also reward F1 train/test from each checkpoint")
    parser.add_argument("--adaptation-episodes", type=int, default=5, help="episodes per Grow-plant test goal")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    runs = [r for r in find_runs(args.runs) if keep(r, args.where)]
    if not runs:
        print("no run directories with metrics found", file=sys.stderr)
        return 2
    tables = args.tables.split(",")
    unknown = set(tables) - set(TABLES)
    if unknown:
        print(f"unknown tables {sorted(unknown)}: choose from {', '.join(TABLES)}", file=sys.stderr)
        return 2
    use_sweep = not args.by_config
    with_checkpoint = [r for r in runs if (r.path / "checkpoint.pt").exists()]
    sections: list[str] = []
    if "architecture" in tables:
        probe = (lambda r: probes.reward_f1(r.path)) if args.probe_reward else None
        groups = paper.grouped(with_checkpoint if probe else runs, paper.architecture_label, use_sweep)
        sections.append(paper.architecture_table(groups, args.out, probe=probe))
    if "imagination" in tables:
        sections.append(paper.imagination_table(paper.grouped(runs, paper.imagination_label, use_sweep), args.out))
    if "discovery" in tables:
        sections.append(paper.discovery_curves(paper.grouped(runs, paper.imagination_label, use_sweep), args.out))
    if "adaptation" in tables and with_checkpoint:
        groups = paper.grouped(with_checkpoint, paper.imagination_label, use_sweep)
        sections.append(paper.adaptation_table(
            groups, args.out, lambda r: probes.adaptation(r.path, episodes_per_goal=args.adaptation_episodes)))
    if "tsne" in tables and with_checkpoint:
        groups = paper.grouped(with_checkpoint, paper.imagination_label, use_sweep)
        sections.append(paper.tsne_figure(groups, args.out, lambda r, goals: probes.goal_embeddings(r.path, goals),
                                          probes.goal_groups()))
    index = "\n\n".join(sections)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "index.md").write_text(index)
    print(index)
    print(f"wrote {args.out}/index.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
