"""The CLI is one package, ``imagine_phys.cli``: the parser lists exactly its command modules, each under the
subcommand contract, and no library module imports the CLI (viz included: it is a leaf the CLI imports)."""

from __future__ import annotations

import argparse
import ast
import importlib
import pkgutil
from pathlib import Path

import imagine_phys
import imagine_phys.cli as cli
from imagine_phys.cli import SUBCOMMANDS, build_parser

PACKAGE = Path(imagine_phys.__file__).parent
CONTRACT = ("HELP", "add_arguments", "run")


def _defines(path: Path) -> set[str]:
    """Top-level names bound in the module at ``path`` (functions, classes, assignments)."""
    names: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names |= {t.id for t in targets if isinstance(t, ast.Name)}
    return names


def _imports(path: Path) -> set[str]:
    """Modules imported by the file at ``path``, at any depth (lazy imports inside functions included)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
    return found


def test_the_parser_lists_exactly_the_command_modules_of_the_package() -> None:
    subparsers = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert sorted(subparsers.choices) == sorted(SUBCOMMANDS)
    commands = {info.name for info in pkgutil.iter_modules(cli.__path__)
                if set(CONTRACT) <= _defines(PACKAGE / "cli" / f"{info.name}.py")}
    assert {f"imagine_phys.cli.{name}" for name in commands} == set(SUBCOMMANDS.values())
    for name, module_name in SUBCOMMANDS.items():
        module = importlib.import_module(module_name)
        assert all(callable(getattr(module, f)) for f in CONTRACT[1:]) and module.HELP, name


def test_no_command_module_lives_outside_the_cli_package() -> None:
    outside = [path.relative_to(PACKAGE) for path in PACKAGE.rglob("*.py")
               if "cli" not in path.relative_to(PACKAGE).parts and set(CONTRACT) <= _defines(path)]
    assert outside == []


def test_no_library_module_imports_the_cli() -> None:
    importers = [path.relative_to(PACKAGE) for path in PACKAGE.rglob("*.py")
                 if "cli" not in path.relative_to(PACKAGE).parts
                 and any(m == "imagine_phys.cli" or m.startswith("imagine_phys.cli.") for m in _imports(path))]
    assert importers == []
