"""``imagine-phys language``: its JSON interface, its tables, and the console script."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from grammar.imagination import METHODS, GoalImaginer, coverage_precision
from grammar.split import make_split
from imagine_phys.cli import main

TYPE_COUNTS = {"type1": 4, "type2": 8, "type3": 4, "type4": 4, "type5": 44}


def _json(capsys: pytest.CaptureFixture[str], *args: str) -> dict:
    assert main(["language", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_without_imagination(capsys: pytest.CaptureFixture[str]) -> None:
    report = _json(capsys)
    assert set(report) == {"train", "test", "extra"}
    assert len(report["train"]) == len(set(report["train"])) == 191
    assert {t: len(g) for t, g in report["test"].items()} == TYPE_COUNTS
    assert len(report["extra"]) == 59
    assert report["train"] == list(make_split().train)


@pytest.mark.parametrize("method", METHODS)
def test_json_with_imagination(capsys: pytest.CaptureFixture[str], method: str) -> None:
    report = _json(capsys, "--imagine", method, "--seed", "3")
    assert set(report) == {"train", "test", "extra", "imagined", "coverage", "precision"}
    test = [g for goals in report["test"].values() for g in goals]
    assert (report["coverage"], report["precision"]) == coverage_precision(report["imagined"], test)
    assert not set(report["imagined"]) & set(report["train"])
    split = make_split()
    expected = GoalImaginer(method, seed=3).update(split.train)
    assert report["imagined"] == list(expected)


def test_json_cgh_numbers(capsys: pytest.CaptureFixture[str]) -> None:
    report = _json(capsys, "--imagine", "cgh")
    assert report["coverage"] == 0.875
    assert report["precision"] == 56 / len(report["imagined"])
    assert _json(capsys, "--imagine", "random", "--seed", "1") != _json(capsys, "--imagine", "random", "--seed", "2")


def test_tables(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["language", "--imagine", "oracle"]) == 0
    out = capsys.readouterr().out
    for text in ("Grasp", "136", "151", "255", "191", "predicate dynamics", "44", "59", "Grow red flower",
                 "coverage 100.0%", "precision 100.0%", "type2 8", "type5 44"):
        assert text in out, text


def test_bad_arguments_exit_with_usage(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in ([], ["language", "--imagine", "dream"], ["fly"]):
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_console_script() -> None:
    script = Path(sys.executable).parent / "imagine-phys"
    if not script.exists():
        pytest.skip("console script not installed in this environment")
    run = subprocess.run([str(script), "language", "--json", "--imagine", "low_coverage", "--seed", "4"],
                         capture_output=True, text=True, check=True)
    report = json.loads(run.stdout)
    assert len(report["train"]) == 191 and len(report["extra"]) == 59
    assert {t: len(g) for t, g in report["test"].items()} == TYPE_COUNTS
    assert report["imagined"] == list(GoalImaginer("low_coverage", seed=4).update(make_split().train))
