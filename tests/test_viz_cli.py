"""``imagine-phys record`` / ``view`` logic and the viewer process handling (loopback only, stopped by PID)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from urllib.parse import unquote

import pytest

from imagine_phys.cli import main
from imagine_phys.viz import viewer
from imagine_phys.viz.readback import read_columns, verify


def test_record_random_kinematic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sub" / "run.rrd"
    status = main(["record", "--env", "kinematic", "--goal", "Go top", "--policy", "random", "--episodes", "2",
                          "--out", str(out), "--seed", "1"])
    assert status == 0 and verify(out).returncode == 0
    assert "recorded 2 episode(s), 100 steps" in capsys.readouterr().out
    cols = read_columns(out)
    assert max(cols["reward/oracle"]["Scalars:scalars"].times["step"]) == 2 * 51 - 1
    assert 2 < len(cols["world/agent"]["Points2D:positions"]) <= 2 * 51  # a row for each state it moved in
    assert [g[0] for g in cols["world/goal"]["Points2D:labels"].values] == ["Go top", "Go top"]


def test_record_expert_physics_grows_the_plant(tmp_path: Path) -> None:
    out = tmp_path / "grow.rrd"
    assert main(["record", "--env", "physics", "--goal", "Grow any plant", "--episodes", "3", "--out", str(out),
                        "--seed", "0"]) == 0
    cols = read_columns(out)
    said = [t[0] for t in cols["episode/descriptions"]["TextDocument:text"].values if "in progress" not in t[0]]
    assert len(said) == 3 and any("Grow any plant" in t for t in said)  # the social partner said it
    assert any(len(j) for j in cols["world/physics/joints"]["LineStrips2D:strips"].values)
    assert any("feeds it" in t[0] for t in cols["episode/contacts"]["TextLog:text"].values)


def test_record_seeded_is_reproducible(tmp_path: Path) -> None:
    args = ["--env", "kinematic", "--policy", "random", "--episodes", "1", "--seed", "5"]
    main(["record", *args, "--out", str(tmp_path / "a.rrd")])
    main(["record", *args, "--out", str(tmp_path / "b.rrd")])
    a, b = (read_columns(tmp_path / n)["world/agent"]["Points2D:positions"].values for n in ("a.rrd", "b.rrd"))
    assert a == b


def test_record_rejects_unknown_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["record", "--policy", str(tmp_path / "missing"), "--out", str(tmp_path / "x.rrd")]) == 2
    assert "--policy" in capsys.readouterr().err


def test_view_dry_run_serves_on_loopback(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rrd = tmp_path / "a.rrd"
    main(["record", "--env", "kinematic", "--policy", "random", "--out", str(rrd)])
    capsys.readouterr()
    assert main(["view", str(rrd), "--web", "--dry-run", "--web-port", "9191", "--grpc-port", "9898"]) == 0
    command, url = capsys.readouterr().out.strip().splitlines()
    assert "--bind 127.0.0.1" in command and "--serve-web" in command and str(rrd) in command
    assert url.startswith("http://127.0.0.1:9191/") and unquote(url).endswith("rerun+http://127.0.0.1:9898/proxy")
    assert main(["view", str(rrd), "--native", "--dry-run"]) == 0
    assert "--serve-web" not in capsys.readouterr().out
    assert main(["view", str(tmp_path / "missing.rrd"), "--dry-run"]) == 2


def test_display_detection() -> None:
    assert viewer.has_display({"DISPLAY": ":0"}, "linux")
    assert viewer.has_display({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    assert not viewer.has_display({}, "linux")
    assert viewer.has_display({}, "darwin")


def test_web_viewer_starts_and_stops_by_pid(tmp_path: Path) -> None:
    rrd = tmp_path / "a.rrd"
    main(["record", "--env", "kinematic", "--policy", "random", "--out", str(rrd)])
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


def test_record_episodes_is_the_recording_record_runs(tmp_path: Path) -> None:
    from imagine_phys.viz.recording import record_episodes

    out = tmp_path / "sub" / "lib.rrd"
    summary = record_episodes("kinematic", "Go top", "random", out, episodes=2, seed=1)
    assert (summary.path, summary.episodes, summary.steps) == (out, 2, 100) and verify(out).returncode == 0
    main(["record", "--env", "kinematic", "--goal", "Go top", "--policy", "random", "--episodes", "2", "--seed", "1",
          "--out", str(tmp_path / "cli.rrd")])
    lib, cli = (read_columns(p)["world/agent"]["Points2D:positions"].values for p in (out, tmp_path / "cli.rrd"))
    assert lib == cli


def test_a_recording_that_fails_leaves_no_folder(tmp_path: Path) -> None:
    from imagine_phys.training.run_dir import RunDirError
    from imagine_phys.viz.recording import record_episodes

    with pytest.raises(RunDirError):
        record_episodes("kinematic", "Go top", str(tmp_path / "no-run"), tmp_path / "sub" / "x.rrd")
    assert not (tmp_path / "sub").exists()


def _interrupt_once_serving(seen: list[int]) -> Callable[[subprocess.Popen[bytes]], None]:
    def serving(proc: subprocess.Popen[bytes]) -> None:
        seen.append(proc.pid)
        raise KeyboardInterrupt  # as Ctrl-C while it serves

    return serving


def test_serve_stops_the_web_viewer_by_pid_on_ctrl_c(tmp_path: Path) -> None:
    rrd = tmp_path / "a.rrd"
    main(["record", "--env", "kinematic", "--policy", "random", "--out", str(rrd)])
    ports = [viewer.free_port(), viewer.free_port()]
    plan = viewer.plan_view([rrd], web=True, web_port=ports[0], grpc_port=ports[1])
    seen: list[int] = []
    assert viewer.serve(plan, ports, on_serving=_interrupt_once_serving(seen), timeout=60) == 0
    assert len(seen) == 1 and viewer.busy_ports(ports) == []
    with pytest.raises(ProcessLookupError):
        os.kill(seen[0], 0)


def test_serve_says_when_the_viewer_does_not_start() -> None:
    plan = viewer.ViewPlan((sys.executable, "-c", "raise SystemExit(3)"), "http://127.0.0.1:1/")
    with pytest.raises(viewer.ViewerError, match=r"did not start \(exit status 3\)"):
        viewer.serve(plan, [viewer.free_port()])


def test_view_refuses_a_port_in_use(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rrd = tmp_path / "a.rrd"
    main(["record", "--env", "kinematic", "--policy", "random", "--out", str(rrd)])
    capsys.readouterr()
    with socket.socket() as taken:
        taken.bind((viewer.HOST, 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert viewer.busy_ports([port, viewer.free_port()]) == [port]
        assert main(["view", str(rrd), "--web", "--web-port", str(port), "--grpc-port", str(viewer.free_port())]) == 2
    assert capsys.readouterr().err.strip() == (f"imagine-phys view: port {port} is in use; pick others with "
                                               "--web-port / --grpc-port")
