"""Flags generated from config dataclasses (``imagine_phys.cli.flags``): type → type/choices/nargs, field docstring →
help; ``imagine-phys train``'s loop flags are LoopConfig's fields, so a field's type or docstring cannot drift from
the flag that sets it."""

from __future__ import annotations

import argparse
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pytest

from imagine_phys.cli import build_parser
from imagine_phys.cli.flags import FieldFlag, add_field_flags, argument_options, field_docs, given_fields, parse_config
from imagine_phys.cli.train import ARCHITECTURES, LOOP_FLAGS, STORED, fresh_config
from imagine_phys.training.loop_config import BackendName, LoopConfig, RewardKind


@dataclass(frozen=True)
class Sample:
    """A config of every supported field type."""

    sizes: tuple[int, ...] = (256, 1536)
    """Batch sizes."""
    fused: bool = True
    """Use the fused kernel."""
    mode: Literal["a", "b"] = "a"
    """Which mode."""
    out: Path = Path("x.json")
    rate: float = 0.5
    """A rate:
    spread over two lines."""


def _option(parser: argparse.ArgumentParser, option: str) -> argparse.Action:
    return next(a for a in parser._actions if option in a.option_strings)


def _train_parser() -> argparse.ArgumentParser:
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser] = next(
        a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return subparsers.choices["train"]


def test_field_docs_reads_the_docstring_below_each_field() -> None:
    assert field_docs(Sample) == {"sizes": "Batch sizes.", "fused": "Use the fused kernel.", "mode": "Which mode.",
                                  "rate": "A rate: spread over two lines."}


def test_argument_options_follow_the_field_type() -> None:
    hints = typing.get_type_hints(Sample)
    assert argument_options(hints["sizes"]) == {"type": int, "nargs": "+"}
    assert argument_options(hints["fused"]) == {"action": argparse.BooleanOptionalAction}
    assert argument_options(hints["mode"]) == {"type": str, "choices": ("a", "b")}
    assert argument_options(hints["out"]) == {"type": Path}
    with pytest.raises(TypeError, match="dict"):
        argument_options(dict[str, int])


def test_parse_config_builds_the_dataclass() -> None:
    assert parse_config(Sample, []) == Sample()
    parsed = parse_config(Sample, ["--sizes", "1", "2", "--no-fused", "--mode", "b", "--out", "y.json", "--rate", "2"])
    assert parsed == Sample(sizes=(1, 2), fused=False, mode="b", out=Path("y.json"), rate=2.0)
    with pytest.raises(SystemExit):
        parse_config(Sample, ["--mode", "c"])


def test_field_flags_default_to_not_given() -> None:
    parser = argparse.ArgumentParser()
    flags = (FieldFlag("mode", flag="kind", note="(default: the config's)"), FieldFlag("rate", default=1.0))
    add_field_flags(parser, Sample, flags)
    assert _option(parser, "--kind").help == "Which mode. (default: the config's)"
    assert given_fields(parser.parse_args([]), flags) == {"rate": 1.0}
    assert given_fields(parser.parse_args(["--kind", "b"]), flags) == {"mode": "b", "rate": 1.0}


def test_train_loop_flags_are_loop_config_fields() -> None:
    parser, docs = _train_parser(), field_docs(LoopConfig)
    for flag in LOOP_FLAGS:
        action = _option(parser, flag.option)
        assert action.help is not None and action.help.startswith(docs[flag.field]), flag
    assert tuple(_option(parser, "--env").choices or ()) == tuple(name.value for name in BackendName)
    assert tuple(_option(parser, "--reward").choices or ()) == typing.get_args(RewardKind)
    assert _option(parser, "--epochs").type is int


def test_train_loop_flags_set_the_loop_fields() -> None:
    argv = ["train", "--env", "physics", "--imagination", "random", "--imagination-from-epoch", "2", "--reward",
            "oracle", "--epochs", "3", "--episodes-per-epoch", "24", "--seed", "7", "--device", "cpu"]
    loop = fresh_config(build_parser().parse_args(argv)).loop
    assert (loop.backend, loop.imagination, loop.imagination_from_epoch, loop.reward, loop.epochs,
            loop.episodes_per_epoch, loop.seed, loop.device) == ("physics", "random", 2, "oracle", 3, 24, 7, "cpu")


def test_resume_checks_every_loop_flag_but_epochs_and_device() -> None:
    assert set(STORED) == {f.dest for f in LOOP_FLAGS if f.field not in ("epochs", "device")} | {"architecture",
                                                                                                 "bf16"}


def test_architecture_choices_are_the_architectures() -> None:
    from imagine_phys.agent.networks import Architecture

    assert tuple(a.value for a in Architecture) == ARCHITECTURES
