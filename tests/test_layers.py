"""The import contracts in pyproject.toml (README.md, Code layout) hold and place every package."""

from __future__ import annotations

import pkgutil
import sys
from pathlib import Path

import pytest

import imagine_phys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = ROOT / "pyproject.toml"


def _contracts() -> list[dict]:
    return tomllib.loads(PYPROJECT.read_text())["tool"]["importlinter"]["contracts"]


def test_import_contracts_hold(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("importlinter")
    from importlinter import configuration
    from importlinter.application import use_cases

    configuration.configure()
    monkeypatch.chdir(ROOT)
    passed = use_cases.lint_imports(str(PYPROJECT), cache_dir=None, no_logo=True, is_debug_mode=True)
    report = capsys.readouterr().out
    assert passed == use_cases.SUCCESS, report
    assert report.count(" KEPT") == len(_contracts()) >= 4


def test_every_package_has_a_layer() -> None:
    """A new subpackage of imagine_phys must be placed in the layers (or be viz, the leaf)."""
    layers = next(c for c in _contracts() if c["type"] == "layers" and "containers" not in c)["layers"]
    named = {name.strip() for layer in layers for name in layer.split("|")}
    packages = {f"imagine_phys.{m.name}" for m in pkgutil.iter_modules(imagine_phys.__path__) if m.ispkg}
    assert {"imagine_phys.scene", "imagine_phys.envs", "imagine_phys.viz"} <= packages
    unplaced = packages - named - {"imagine_phys.viz"}
    assert not unplaced, f"packages without a layer in pyproject.toml: {sorted(unplaced)}"
    viz_forbidden = next(c for c in _contracts() if c["type"] == "forbidden")
    assert viz_forbidden["forbidden_modules"] == ["imagine_phys.viz"]
    assert set(viz_forbidden["source_modules"]) == named - {"imagine_phys.cli"}
