"""Checked types: the vocabulary enums (one per vocabulary, ``str``-valued), the PEP 561 markers, and the mypy
configuration in ``pyproject.toml`` (strict enough to catch a reused variable and a too-wide return type)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from grammar.imagination import METHODS, Method
from imagine_phys.agent.networks import Architecture
from imagine_phys.envs.registry import BACKENDS, ENVS, BackendName, make_backend
from imagine_phys.experiments import compare
from imagine_phys.reward.models import RewardArchitecture, RewardModelConfig
from imagine_phys.reward.table import TableConfig
from imagine_phys.training.config import IMAGINATION_METHODS, NO_IMAGINATION, PAPER, TrainConfig
from imagine_phys.training.evaluation import ENV_IDS

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

ENUMS = (BackendName, Architecture, RewardArchitecture, Method)


@pytest.mark.parametrize("enum", ENUMS, ids=lambda e: e.__name__)
def test_vocabulary_enums_behave_as_their_strings(enum: type) -> None:
    for member in enum:
        assert member == member.value and isinstance(member, str)
        assert enum(member.value) is member
        assert f"{member}" == str(member) == member.value  # f-strings and logs show the value, not Enum.NAME
        assert json.dumps({"k": member}) == json.dumps({"k": member.value})
        assert {member.value: 1}[member] == 1  # dict keys written as plain strings still match
    with pytest.raises(ValueError):
        enum("no-such-value")


def test_backend_names_are_derived_from_the_enum() -> None:
    names = [b.value for b in BackendName]
    assert names == ["kinematic", "physics"]
    assert list(BACKENDS) == names
    assert [entry.backend for entry in ENVS] == list(BackendName)
    assert ENV_IDS == {"kinematic": "ImaginePhys/PlaygroundKinematic-v0", "physics": "ImaginePhys/PlaygroundPhysics-v0"}
    assert compare.BACKENDS == ("kinematic", "physics")
    assert all(type(b) is str for b in compare.BACKENDS)  # written to comparison.json as they were
    # the registered env specs keep plain strings in their kwargs (gymnasium serialises specs)
    import gymnasium as gym

    import imagine_phys  # noqa: F401  (registers the envs)

    assert type(gym.spec("ImaginePhys/PlaygroundPhysics-v0").kwargs["backend"]) is str
    with pytest.raises(ValueError, match="unknown backend 'bogus': backends are kinematic, physics"):
        make_backend("bogus", 1)
    assert type(make_backend(BackendName.KINEMATIC, 2)).__name__ == "KinematicBackend"
    assert type(make_backend("kinematic", 2)).__name__ == "KinematicBackend"


def test_imagination_methods_are_derived_from_the_grammar_enum() -> None:
    assert (NO_IMAGINATION, *METHODS) == IMAGINATION_METHODS
    assert IMAGINATION_METHODS == ("none", "cgh", "low_coverage", "low_precision", "oracle", "random")
    assert tuple(m.value for m in Method) == METHODS


def test_reward_architectures_are_derived_from_the_enum() -> None:
    assert TableConfig().architectures == ("mar", "far")
    assert RewardModelConfig().architecture is RewardArchitecture.MAR
    assert RewardModelConfig(architecture="far").architecture == RewardArchitecture.FAR  # JSON and scripts pass strings


def test_config_json_with_plain_strings_loads_as_enums() -> None:
    """A config.json written before the enums (plain strings) loads, and turns the strings into enum members."""
    data = json.loads(json.dumps(PAPER.to_dict()))
    assert data["loop"]["backend"] == "kinematic" and data["ddpg"]["architecture"] == "ma"
    data["loop"]["backend"] = "physics"
    data["ddpg"]["architecture"] = "fa"
    data["reward_model"]["architecture"] = "far"
    config = TrainConfig.from_dict(data)
    assert config.loop.backend is BackendName.PHYSICS
    assert config.ddpg.architecture is Architecture.FLAT
    assert config.reward_model.architecture is RewardArchitecture.FAR
    assert config.to_dict() == data
    assert TrainConfig.from_dict(PAPER.to_dict()) == PAPER
    with pytest.raises(ValueError):
        TrainConfig.from_dict({**data, "loop": {**data["loop"], "backend": "bogus"}})


def test_packages_ship_py_typed_markers() -> None:
    package_data = PYPROJECT["tool"]["setuptools"]["package-data"]
    for package in ("imagine_phys", "grammar"):
        assert (ROOT / package / "py.typed").is_file()
        assert "py.typed" in package_data[package]


def test_mypy_is_configured_strictly_for_both_packages() -> None:
    config = PYPROJECT["tool"]["mypy"]
    assert config["files"] == ["imagine_phys", "grammar"]
    assert config["python_version"] == "3.10"
    for flag in ("disallow_untyped_defs", "disallow_incomplete_defs", "check_untyped_defs", "warn_unused_ignores",
                 "warn_redundant_casts", "no_implicit_optional", "strict_equality"):
        assert config[flag] is True, flag
    assert any(dep.startswith("mypy") for dep in PYPROJECT["project"]["optional-dependencies"]["dev"])
    assert "\nmypy\n" in (ROOT / ".ci" / "run").read_text()


_FAULTS = '''
from __future__ import annotations


class Module:
    def eval(self) -> Module:
        return self


class OrNet(Module):
    pass


def freeze(module: Module) -> Module:
    return module.eval()


def load() -> OrNet:
    return freeze(OrNet())  # fault: a Module returned where an OrNet is declared


def report(summaries: dict[str, float | None], backends: tuple[str, str]) -> list[str]:
    lines = []
    for b in summaries.values():
        lines.append(f"{b}")
    for b in backends:  # fault: the variable reused with another type
        lines.append(str(b))
    return lines


def untyped(x):  # fault: not annotated
    return x
'''


def test_mypy_config_catches_the_faults_of_issue_15(tmp_path: Path) -> None:
    """The project's configuration flags a too-wide return type, a variable reused with another type, and a
    function without annotations (the kinds of fault mypy found in ``or_net.py`` and ``compare_report.py``)."""
    api = pytest.importorskip("mypy.api")
    source = tmp_path / "faults.py"
    source.write_text(_FAULTS)
    out, err, status = api.run([
        "--config-file", str(ROOT / "pyproject.toml"), "--cache-dir", str(tmp_path / "cache"), str(source),
    ])
    assert status == 1, out + err
    lines = {i for i, text in enumerate(_FAULTS.splitlines(), start=1) if "# fault:" in text}
    found = {int(line.split(":")[1]) for line in out.splitlines() if line.startswith(str(source))}
    assert found == lines, out
    assert "Incompatible return value type" in out  # OrNet declared, Module returned
    assert "Incompatible types in assignment" in out  # the reused variable
    assert "Function is missing a type annotation" in out


def test_enum_config_fields_become_command_line_choices() -> None:
    """``LoopConfig.backend`` is a ``BackendName``: its flag offers the enum's values, as the ``Literal`` did."""
    import argparse

    from imagine_phys.cli.flags import FieldFlag, add_field_flags, argument_options
    from imagine_phys.training.loop_config import LoopConfig

    assert argument_options(BackendName) == {"type": str, "choices": ("kinematic", "physics")}
    parser = argparse.ArgumentParser()
    add_field_flags(parser, LoopConfig, [FieldFlag("backend", flag="env")])
    assert parser.parse_args(["--env", "physics"]).env == BackendName.PHYSICS
    with pytest.raises(SystemExit):
        parser.parse_args(["--env", "bogus"])
