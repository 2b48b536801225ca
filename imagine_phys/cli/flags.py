"""Command-line flags generated from a config dataclass: a field's type gives the flag's type (a ``Literal`` or a
``str``-valued ``Enum`` its choices, a ``tuple[X, ...]`` several values, a ``bool`` a ``--x/--no-x`` pair) and its
docstring gives the help.

``imagine-phys train`` exposes some :class:`~imagine_phys.training.loop_config.LoopConfig` fields through
:func:`add_field_flags` (defaults None: the preset decides); the benchmark scripts expose every field of their own
config with :func:`parse_config`. Light: argparse, ast and inspect only.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import enum
import inspect
import itertools
import textwrap
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

Config = TypeVar("Config")


@dataclass(frozen=True)
class FieldFlag:
    """How one field of a config dataclass appears on a command line."""

    field: str
    flag: str | None = None
    """The option's name where it is not the field's (``env`` for ``backend``)."""
    choices: tuple[str, ...] | None = None
    """Allowed values of a ``str`` field whose type does not spell them (a ``Literal`` does)."""
    default: Any = None
    """The value when the flag is not given (None: not given, the config decides)."""
    note: str = ""
    """Appended to the field's docstring in the help (what the default is here)."""

    @property
    def dest(self) -> str:
        """The attribute of the parsed namespace."""
        return self.flag or self.field

    @property
    def option(self) -> str:
        """The option as typed: ``--episodes-per-epoch``."""
        return "--" + self.dest.replace("_", "-")


def field_docs(cls: type) -> dict[str, str]:
    """Each field's docstring (the string literal right below it in the class body), by field name."""
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0]
    assert isinstance(body, ast.ClassDef)
    docs: dict[str, str] = {}
    for node, after in itertools.pairwise(body.body):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def argument_options(annotation: Any) -> dict[str, Any]:
    """The ``add_argument`` keywords for a field of type ``annotation`` (``type``, ``choices``, ``nargs``,
    ``action``); an unsupported type is a TypeError, so a new field cannot slip through as a string."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if annotation is bool:
        return {"action": argparse.BooleanOptionalAction}
    if origin is typing.Literal:
        return {"type": type(args[0]), "choices": args}
    if isinstance(annotation, type) and issubclass(annotation, str) and issubclass(annotation, enum.Enum):
        return {"type": str, "choices": tuple(member.value for member in annotation)}  # as a Literal of its values
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return {"type": args[0], "nargs": "+"}
    if annotation in (int, float, str, Path):
        return {"type": annotation}
    raise TypeError(f"no command-line flag for a field of type {annotation!r}")


def add_field_flags(parser: argparse.ArgumentParser, cls: type, flags: Sequence[FieldFlag]) -> None:
    """One option per entry of ``flags``, typed and documented by the field of ``cls`` it names."""
    hints, docs = typing.get_type_hints(cls), field_docs(cls)
    for flag in flags:
        options = argument_options(hints[flag.field])
        if flag.choices is not None:
            options["choices"] = flag.choices
        text = " ".join(part for part in (docs.get(flag.field, ""), flag.note) if part)
        parser.add_argument(flag.option, dest=flag.dest, default=flag.default, help=text or None, **options)


def given_fields(args: argparse.Namespace, flags: Sequence[FieldFlag]) -> dict[str, Any]:
    """Field name → value of every flag of ``flags`` that has a value (given, or a default other than None)."""
    values = {flag.field: getattr(args, flag.dest) for flag in flags}
    return {name: value for name, value in values.items() if value is not None}


def config_parser(cls: type, description: str | None = None) -> argparse.ArgumentParser:
    """A parser with one option per field of the dataclass ``cls``, defaulting to the field's default."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    flags = [FieldFlag(f.name, default=_default(f), note="(default: %(default)s)") for f in dataclasses.fields(cls)]
    add_field_flags(parser, cls, flags)
    return parser


def _default(spec: dataclasses.Field[Any]) -> Any:
    """A field's default value (built by its factory where it has one)."""
    if spec.default is not dataclasses.MISSING:
        return spec.default
    if spec.default_factory is not dataclasses.MISSING:
        return spec.default_factory()
    raise TypeError(f"field {spec.name!r} has no default: a config on the command line needs one for every field")


def parse_config(cls: type[Config], argv: Sequence[str] | None = None, *, description: str | None = None) -> Config:
    """An instance of the dataclass ``cls`` from the command line (its defaults where a flag is not given)."""
    args = config_parser(cls, description).parse_args(argv)
    hints = typing.get_type_hints(cls)
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    return cls(**{name: tuple(v) if typing.get_origin(hints[name]) is tuple else v for name, v in values.items()})
