"""``imagine-phys record`` / ``view`` logic and the viewer process handling (loopback only, stopped by PID)."""

from __future__ import annotations

import os
from pathlib import Path
from urllib.parse import unquote

import pytest

from imagine_phys.record_cli import record_main, view_main
from imagine_phys.viz import viewer
from imagine_phys.viz.readback import read_columns, verify


def test_record_random_kinematic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sub" / "run.rrd"
    status = record_main(["--env", "kinematic", "--goal", "Go top", "--policy", "random", "--episodes", "2",
                          "--out", str(out), "--seed", "1"])
    assert status == 0 and verify(out).returncode == 0
    assert "recorded 2 episode(s), 100 steps" in capsys.readouterr().out
    cols = read_columns(out)
    assert max(cols["reward/oracle"]["Scalars:scalars"].times["step"]) == 2 * 51 - 1
    assert 2 < len(cols["world/agent"]["Points2D:positions"]) <= 2 * 51  # a row for each state it moved in
    assert [g[0] for g in cols["world/goal"]["Points2D:labels"].values] == ["Go top", "Go top"]


def test_record_expert_physics_grows_the_plant(tmp_path: Path) -> None:
    out = tmp_path / "grow.rrd"
    assert record_main(["--env", "physics", "--goal", "Grow any plant", "--episodes", "3", "--out", str(out),
                        "--seed", "0"]) == 0
    cols = read_columns(out)
    said = [t[0] for t in cols["episode/descriptions"]["TextDocument:text"].values if "in progress" not in t[0]]
    assert len(said) == 3 and any("Grow any plant" in t for t in said)  # the social partner said it
    assert any(len(j) for j in cols["world/physics/joints"]["LineStrips2D:strips"].values)
    assert any("feeds it" in t[0] for t in cols["episode/contacts"]["TextLog:text"].values)


def test_record_seeded_is_reproducible(tmp_path: Path) -> None:
    args = ["--env", "kinematic", "--policy", "random", "--episodes", "1", "--seed", "5"]
    record_main([*args, "--out", str(tmp_path / "a.rrd")])
    record_main([*args, "--out", str(tmp_path / "b.rrd")])
    a, b = (read_columns(tmp_path / n)["world/agent"]["Points2D:positions"].values for n in ("a.rrd", "b.rrd"))
    assert a == b


def test_record_rejects_unknown_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert record_main(["--policy", str(tmp_path / "missing"), "--out", str(tmp_path / "x.rrd")]) == 2
    assert "--policy" in capsys.readouterr().err


def test_view_dry_run_serves_on_loopback(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rrd = tmp_path / "a.rrd"
    record_main(["--env", "kinematic", "--policy", "random", "--out", str(rrd)])
    capsys.readouterr()
    assert view_main([str(rrd), "--web", "--dry-run", "--web-port", "9191", "--grpc-port", "9898"]) == 0
    command, url = capsys.readouterr().out.strip().splitlines()
    assert "--bind 127.0.0.1" in command and "--serve-web" in command and str(rrd) in command
    assert url.startswith("http://127.0.0.1:9191/") and unquote(url).endswith("rerun+http://127.0.0.1:9898/proxy")
    assert view_main([str(rrd), "--native", "--dry-run"]) == 0
    assert "--serve-web" not in capsys.readouterr().out
    assert view_main([str(tmp_path / "missing.rrd"), "--dry-run"]) == 2


def test_display_detection() -> None:
    assert viewer.has_display({"DISPLAY": ":0"}, "linux")
    assert viewer.has_display({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    assert not viewer.has_display({}, "linux")
    assert viewer.has_display({}, "darwin")


def test_web_viewer_starts_and_stops_by_pid(tmp_path: Path) -> None:
    rrd = tmp_path / "a.rrd"
    record_main(["--env", "kinematic", "--policy", "random", "--out", str(rrd)])
    web, grpc = viewer.free_port(), viewer.free_port()
    plan = viewer.plan_view([rrd], web=True, web_port=web, grpc_port=grpc)
    proc = viewer.start(plan)
    try:
        assert viewer.wait_until_serving(proc, [web, grpc], timeout=60)
    finally:
        viewer.stop(proc)
    assert proc.poll() is not None
    with pytest.raises(ProcessLookupError):
        os.kill(proc.pid, 0)
    assert not viewer.port_open(web) and not viewer.port_open(grpc)
