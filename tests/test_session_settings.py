"""What ``conftest.py`` guarantees every test: one torch thread and an OR net cache outside the user's home."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import torch

from imagine_phys.reward.or_net import CACHE_ENV, default_cache_dir


def test_torch_runs_on_one_thread() -> None:
    assert torch.get_num_threads() == 1


def test_a_thread_count_set_by_one_test_does_not_leak_into_the_next_part_one() -> None:
    torch.set_num_threads(2)  # the next test checks that the autouse fixture pins it back
    assert torch.get_num_threads() == 2


def test_a_thread_count_set_by_one_test_does_not_leak_into_the_next_part_two() -> None:
    assert torch.get_num_threads() == 1


def test_or_net_cache_is_the_session_temporary_directory(session_cache_dir: Path) -> None:
    assert default_cache_dir() == session_cache_dir and session_cache_dir.is_dir()
    assert not session_cache_dir.resolve().is_relative_to(Path.home().resolve())


def test_subprocesses_inherit_the_cache(session_cache_dir: Path) -> None:
    code = "from imagine_phys.reward.or_net import default_cache_dir; print(default_cache_dir())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "XDG_CACHE_HOME": ""}).stdout.strip()
    assert Path(out) == session_cache_dir and os.environ[CACHE_ENV] == str(session_cache_dir)
