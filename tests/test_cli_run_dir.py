"""The run directory behind ``train --resume``: metric rewrites are atomic, a killed append's partial last line is
tolerated, stale temporary files go, and a directory with no checkpoint holds no run yet."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from imagine_phys.cli.common import dumps
from imagine_phys.training import run_dir as run_dir_module
from imagine_phys.training.run_dir import RunDir, RunDirError


def _rows(n: int) -> list[dict]:
    return [{"epoch": e, "episodes": 24 * e, "sr_train": e / 10, "reward_f1": float("nan")} for e in range(1, n + 1)]


def _filled(tmp_path: Path, n: int = 3) -> RunDir:
    run = RunDir(tmp_path / "run")
    for row in _rows(n):
        run.append_metrics(row)
    return run


def test_a_kill_during_the_metrics_rewrite_keeps_the_history(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = _filled(tmp_path)
    before = {name: (run.path / name).read_bytes() for name in ("metrics.jsonl", "metrics.csv")}

    def killed(src: str, dst: str) -> None:
        raise KeyboardInterrupt  # the process dies where the old code had already unlinked both files

    monkeypatch.setattr(run_dir_module.os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        run.truncate_metrics(2)
    assert {name: (run.path / name).read_bytes() for name in before} == before
    assert sorted(p.name for p in run.path.iterdir()) == ["metrics.csv", "metrics.jsonl"]  # no temporary left


def test_truncation_keeps_the_checkpointed_epochs_in_both_files(tmp_path: Path) -> None:
    run = _filled(tmp_path)
    run.truncate_metrics(2)
    assert [r["epoch"] for r in run.read_metrics()] == [1, 2]
    lines = (run.path / "metrics.csv").read_text().splitlines()
    assert lines[0] == "episodes,epoch,reward_f1,sr_train" and [line.split(",")[1] for line in lines[1:]] == ["1", "2"]
    run.append_metrics(_rows(3)[2])  # appending after a rewrite keeps one header
    assert (run.path / "metrics.csv").read_text().count("episodes,epoch") == 1
    run.truncate_metrics(0)
    run.append_metrics(_rows(1)[0])
    assert (run.path / "metrics.csv").read_text().splitlines()[0] == "episodes,epoch,reward_f1,sr_train"


def test_a_partial_last_line_is_dropped_and_a_bad_middle_line_refused(tmp_path: Path) -> None:
    run = _filled(tmp_path, 2)
    path = run.path / "metrics.jsonl"
    with open(path, "a") as handle:
        handle.write('{"epoch": 3, "episo')
    assert [r["epoch"] for r in run.read_metrics()] == [1, 2]
    run.truncate_metrics(2)
    assert path.read_text().endswith("}\n") and len(path.read_text().splitlines()) == 2
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "{garbage", lines[1]]) + "\n")
    with pytest.raises(RunDirError, match="line 2"):
        run.read_metrics()


def test_stale_temporaries_are_removed_and_others_kept(tmp_path: Path) -> None:
    run = _filled(tmp_path, 1)
    stale = [run.path / ".checkpoint.pt.abc123.tmp", run.path / ".metrics.jsonl.x.tmp"]
    keep = run.path / ".notes.tmp"
    for path in (*stale, keep):
        path.write_bytes(b"x")
    assert sorted(run.remove_stale_temps()) == sorted(stale)
    assert not any(p.exists() for p in stale) and keep.exists()


def test_a_directory_without_checkpoint_holds_no_run_yet(tmp_path: Path) -> None:
    run = _filled(tmp_path, 1)
    run.write_config({"first": 1}, resume=False)
    run.write_config({"second": 2}, resume=False)  # killed in its first epoch: start again
    assert json.loads((run.path / "config.json").read_text()) == {"second": 2}
    assert run.read_metrics() == []
    run.save_checkpoint({"epoch": 1})
    with pytest.raises(RunDirError, match="--resume"):
        run.write_config({"third": 3}, resume=False)


def test_a_config_that_is_not_json_is_named(tmp_path: Path) -> None:
    run = RunDir(tmp_path)
    (tmp_path / "config.json").write_text('{"loop": ')
    with pytest.raises(RunDirError, match=r"config\.json cannot be read"):
        run.read_config()


def test_json_output_is_strict() -> None:
    text = dumps({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -math.inf}, "e": 0.5})
    assert text == '{"a": null, "b": [1.0, null], "c": {"d": null}, "e": 0.5}'
