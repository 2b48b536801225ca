"""The CPU named in stored results."""

from __future__ import annotations

from pathlib import Path

import pytest

from imagine_phys.experiments import machine


def test_cpu_model_reads_the_model_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 7B13\nflags\t: avx2\n")
    real_path = machine.Path
    monkeypatch.setattr(machine, "Path", lambda p: cpuinfo if p == "/proc/cpuinfo" else real_path(p))
    assert machine.cpu_model() == "AMD EPYC 7B13"


def test_cpu_model_falls_back_without_cpuinfo(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(machine, "Path", lambda p: Path("/nonexistent/cpuinfo"))
    monkeypatch.setattr(machine.platform, "processor", lambda: "")
    monkeypatch.setattr(machine.platform, "machine", lambda: "x86_64")
    assert machine.cpu_model() == "x86_64"


def test_provenance_names_the_cpu_and_the_command_that_reproduces_a_result() -> None:
    record = machine.provenance("bench_physics_gil", ["--sizes", "1024", "--json", "out.json"])
    assert record == {"cpu": machine.cpu_model(),
                      "command": "python scripts/bench_physics_gil.py --sizes 1024 --json out.json"}
