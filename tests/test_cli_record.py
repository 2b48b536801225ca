"""``imagine-phys record`` checks goal, policy and output path before writing, and never leaves half a file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from imagine_phys.cli import main

QUICK = ["record", "--env", "kinematic", "--policy", "random", "--episodes", "1"]


def _record(*args: str) -> int:
    return main([*QUICK, *args])


def test_a_bad_goal_leaves_an_existing_file_byte_for_byte(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "existing.rrd"
    assert _record("--out", str(out)) == 0
    before = out.read_bytes()
    capsys.readouterr()
    assert _record("--goal", "Grasp purple cat", "--out", str(out)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'purple'" in err and "red, blue, green" in err
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing.rrd"]


@pytest.mark.parametrize("args, words", [
    (["--goal", "Grasp purple cat"], ["'purple'"]),
    (["--goal", "Fly red cat"], ["'Fly'", "Grasp"]),
    (["--policy", "nowhere"], ["--policy", "'expert', 'random'"]),
    (["--episodes", "0"], ["--episodes", "at least 1"]),
])
def test_refusals_leave_no_file_at_a_new_path(tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
                                              words: list[str]) -> None:
    assert _record(*args, "--out", str(tmp_path / "new.rrd")) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words), err
    assert list(tmp_path.iterdir()) == []


def test_a_run_directory_without_checkpoint_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({}))
    assert _record("--policy", str(run), "--out", str(tmp_path / "new.rrd")) == 2
    assert "checkpoint.pt" in capsys.readouterr().err
    assert not (tmp_path / "new.rrd").exists()


@pytest.mark.parametrize("name, words", [("run.txt", "ends in .rrd"), ("afile/run.rrd", "is a file"),
                                         ("adir", "is a directory")])
def test_bad_output_paths(tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, words: str) -> None:
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("")
    assert _record("--out", str(tmp_path / name)) == 2
    assert words in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "afile"]


def test_a_failure_while_recording_removes_the_temporary_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "existing.rrd"
    assert _record("--out", str(out)) == 0
    before = out.read_bytes()
    from imagine_phys.viz import wrappers

    def broken_step(self: object, action: object) -> None:
        raise RuntimeError("simulated crash mid-recording")

    monkeypatch.setattr(wrappers.RecordEpisodes, "step", broken_step)
    with pytest.raises(RuntimeError, match="simulated"):
        _record("--out", str(out))
    with pytest.raises(RuntimeError, match="simulated"):
        _record("--out", str(tmp_path / "new" / "deeper" / "run.rrd"))  # the folders it made go too
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing.rrd"]
