"""``imagine-phys language``: the goal sets (docs/language.md) and, optionally, the goals an imagination method
invents."""

from __future__ import annotations

import argparse
import json
from typing import Any

from grammar.goals import GoalError, extra_strings, parse
from grammar.imagination import METHODS, GoalImaginer, coverage_precision
from grammar.split import TYPE_DESCRIPTIONS, TYPE_NAMES, make_split
from grammar.vocabulary import DEFAULT_VOCABULARY

HELP = "Show the goal language: train/test/extra goals, and goals imagined from G_train."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``language`` subcommand."""
    parser.add_argument("--imagine", choices=METHODS, default=None, metavar="METHOD",
                        help=f"imagine goals from all of G_train with this method ({', '.join(METHODS)})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the randomised imagination variants")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")


def language_report(imagine: str | None = None, seed: int = 0) -> dict[str, Any]:
    """The ``--json`` object: train, test (by type), extra, and with ``imagine`` the imagined goals and quality."""
    split = make_split()
    report: dict[str, Any] = {
        "train": list(split.train),
        "test": {t: list(split.test_by_type[t]) for t in TYPE_NAMES},
        "extra": list(extra_strings()),
    }
    if imagine is not None:
        imaginer = GoalImaginer(imagine, seed=seed, test_goals=split.test, train_goals=split.train)
        imagined = imaginer.update(split.train)
        quality = coverage_precision(imagined, split.test)
        report |= {"imagined": list(imagined), "coverage": quality.coverage, "precision": quality.precision}
    return report


def classify(goal: str) -> str:
    """What an imagined string is: ``train``, a test type, ``unachievable`` (parses, outside G_A) or ``invalid``."""
    split = make_split()
    if goal in split.train:
        return "train"
    kind = split.type_of(goal)
    if kind is not None:
        return kind
    try:
        parse(goal)
    except GoalError:
        return "invalid"
    return "unachievable"


def run(args: argparse.Namespace) -> int:
    """Print the report as JSON or as rich tables."""
    report = language_report(args.imagine, args.seed)
    if args.json:
        print(json.dumps(report))
    else:
        _print_tables(report, args.imagine, args.seed)
    return 0


def _print_tables(report: dict[str, Any], method: str | None, seed: int) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    test = [g for t in TYPE_NAMES for g in report["test"][t]]
    by_predicate = Table(title="Achievable goals G_A by predicate")
    for column in ("predicate", "G_A", "train", "test"):
        by_predicate.add_column(column, justify="left" if column == "predicate" else "right")
    for predicate in (*DEFAULT_VOCABULARY.predicates, None):
        train_n = sum(1 for g in report["train"] if predicate is None or g.split()[0] == predicate)
        test_n = sum(1 for g in test if predicate is None or g.split()[0] == predicate)
        by_predicate.add_row(predicate or "total", str(train_n + test_n), str(train_n), str(test_n))
    console.print(by_predicate)
    by_type = Table(title="Test goals by generalization type")
    for column in ("type", "name", "goals", "example"):
        by_type.add_column(column, justify="right" if column == "goals" else "left")
    for t in TYPE_NAMES:
        goals = report["test"][t]
        by_type.add_row(t, TYPE_DESCRIPTIONS[t], str(len(goals)), goals[0] if goals else "")
    console.print(by_type)
    console.print(f"Extra strings (not goals): {len(report['extra'])}")
    if method is None:
        return
    imagined = Table(title=f"Goals imagined by {method} (seed {seed}) from all of G_train")
    imagined.add_column("goal")
    imagined.add_column("kind")
    kinds: dict[str, int] = {}
    for goal in report["imagined"]:
        kind = classify(goal)
        kinds[kind] = kinds.get(kind, 0) + 1
        imagined.add_row(goal, kind)
    console.print(imagined)
    console.print("By kind: " + ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())))
    console.print(
        f"{len(report['imagined'])} imagined; coverage {report['coverage']:.1%} of G_test, "
        f"precision {report['precision']:.1%}"
    )
