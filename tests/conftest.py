"""Session-wide test settings: one torch thread (the test machines have few cores, shared), and the OR net's
weight cache in a per-session temporary directory, so that tests never write to the user's home.

The cache is set through the ``IMAGINE_PHYS_CACHE`` environment variable (``imagine_phys.reward.or_net``) rather
than by patching, so that commands the tests start as subprocesses use it too.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch

from imagine_phys.reward.or_net import CACHE_ENV

_CACHE_DIR = pytest.StashKey[Path]()
_PREVIOUS_CACHE = pytest.StashKey[str | None]()


def pytest_configure(config: pytest.Config) -> None:
    """Pin torch to one thread and point the OR net cache at a fresh temporary directory, before collection."""
    torch.set_num_threads(1)
    config.stash[_PREVIOUS_CACHE] = os.environ.get(CACHE_ENV)
    cache = Path(tempfile.mkdtemp(prefix="imagine_phys_cache_"))
    config.stash[_CACHE_DIR] = cache
    os.environ[CACHE_ENV] = str(cache)


def pytest_unconfigure(config: pytest.Config) -> None:
    """Remove the session's cache directory and restore the variable as it was."""
    cache = config.stash.get(_CACHE_DIR, None)
    if cache is None:
        return
    shutil.rmtree(cache, ignore_errors=True)
    previous = config.stash.get(_PREVIOUS_CACHE, None)
    if previous is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = previous


@pytest.fixture(autouse=True)
def _one_torch_thread() -> Iterator[None]:
    """Re-pin before every test: library code such as a sweep trial may set its own thread count."""
    torch.set_num_threads(1)
    yield


@pytest.fixture(scope="session")
def session_cache_dir(pytestconfig: pytest.Config) -> Path:
    """The temporary directory this session's OR net weights are cached in."""
    return pytestconfig.stash[_CACHE_DIR]
