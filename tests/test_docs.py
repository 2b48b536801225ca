"""The project documents itself: citations point at design notes under docs/, and the notes agree with the code."""

from __future__ import annotations

import ast
import dataclasses
import re
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.training.config import PRESETS

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SUFFIXES = (".py", ".md", ".toml")
SKIPPED_DIRS = {".venv", ".git", "runs"}
#: References to files outside the repository: the project's former internal spec and the sibling ``shared`` folder.
FORBIDDEN = (re.compile(r"\bSPEC\b"), re.compile(r"\.\./shared\b"))

DOC_PATH = re.compile(r"docs/[\w./-]+\.md")
#: ``(docs/<note>.md, Heading)`` (or ``; docs/<note>.md, Heading`` after a first one) in code; the heading ends at
#: ``)``, ``;`` or ``:``.
CODE_CITATION = re.compile(r"(?:\(|; )(docs/[\w/-]+\.md), ([^;:()\n]+)")
#: ``[file.md](file.md), Heading`` between notes; the heading ends at ``)``, ``;`` or ``.``.
NOTE_CITATION = re.compile(r"\]\(([\w-]+\.md)\), ([^;().]+)")
NOTE_LINK = re.compile(r"\]\(([\w./-]+\.md)(#[\w-]+)?\)|\]\((#[\w-]+)\)")


@cache
def repo_files() -> tuple[str, ...]:
    """Tracked and not-ignored files (relative paths) with a checked suffix, outside .venv, .git and runs."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT, capture_output=True, check=True, text=True,
        ).stdout.split("\0")
    except (OSError, subprocess.CalledProcessError):  # not a git checkout (e.g. an unpacked sdist): walk the tree
        listed = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()]
    files = [f for f in listed if f.endswith(SUFFIXES) and not SKIPPED_DIRS & set(Path(f).parts)]
    return tuple(sorted(f for f in files if (ROOT / f).is_file()))


def text_of(path: str) -> str:
    return (ROOT / path).read_text(encoding="utf-8")


def headings(note: Path) -> set[str]:
    """Section headings of a Markdown note."""
    return {m.group(1).strip() for m in re.finditer(r"^#{1,6} (.+)$", note.read_text(encoding="utf-8"), re.M)}


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lowercase, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")


def forbidden_mentions(text: str) -> list[str]:
    return [m.group(0) for pattern in FORBIDDEN for m in pattern.finditer(text)]


def test_the_scan_sees_the_code_tests_configs_and_notes():
    files = set(repo_files())
    for expected in ("README.md", "pyproject.toml", "grammar/vocabulary.py", "tests/test_docs.py",
                     "configs/sweeps/quick_imagination.toml", "docs/README.md"):
        assert expected in files
    assert not [f for f in files if f.startswith((".venv/", "runs/"))]


def test_forbidden_patterns_catch_outside_references():
    word, folder = "SP" + "EC", ".." + "/shared"  # spelt in pieces so that this file passes its own scan
    assert forbidden_mentions(f"see {word} §2.1") == [word]
    assert forbidden_mentions(f"written in {word}.md") == [word]
    assert forbidden_mentions(f"read {folder}/paper/x.txt") == [folder]
    assert forbidden_mentions(f"{word}_TOML = 1; spec = SplitSpec(); see docs/playground.md") == []


def test_no_file_refers_outside_the_repository():
    offenders = {f: forbidden_mentions(text_of(f)) for f in repo_files()}
    assert {f: found for f, found in offenders.items() if found} == {}


def test_every_cited_doc_exists():
    missing = {(f, p) for f in repo_files() for p in DOC_PATH.findall(text_of(f)) if not (ROOT / p).is_file()}
    assert missing == set()


def test_code_citations_name_a_section_of_their_note():
    cited = [(f, path, section.strip()) for f in repo_files() if not f.startswith("docs/")
             for path, section in CODE_CITATION.findall(text_of(f))]
    assert len(cited) > 50  # the notes are what the code refers to
    bad = [(f, path, section) for f, path, section in cited if section not in headings(ROOT / path)]
    assert bad == []


def test_notes_link_and_cite_sections_that_exist():
    for note in sorted(DOCS.glob("*.md")):
        text = " ".join(note.read_text(encoding="utf-8").split())  # citations may wrap across lines
        for target, section in NOTE_CITATION.findall(text):
            assert section.strip() in headings(DOCS / target), f"{note.name}: {target}, {section}"
        for target, fragment, local in NOTE_LINK.findall(text):
            page = DOCS / target if target else note
            assert page.is_file(), f"{note.name} links to a missing {target}"
            wanted = (fragment or local).lstrip("#")
            if wanted:
                assert wanted in {anchor(h) for h in headings(page)}, f"{note.name}: {target}#{wanted}"


def test_every_note_is_indexed_and_the_index_is_linked_from_the_readme():
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    notes = {p.name for p in DOCS.glob("*.md")} - {"README.md"}
    assert notes, "docs/ holds no design notes"
    assert {n for n in notes if f"]({n})" not in index} == set()
    assert "](docs/README.md)" in text_of("README.md")


def table_rows(note: str) -> dict[str, list[str]]:
    """Rows of a note's Markdown tables keyed by a backticked first cell: ``| `name` | a | b |`` → [a, b]."""
    rows = {}
    for line in (DOCS / note).read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and re.fullmatch(r"`[\w./ `]+`", cells[0]):
            rows[cells[0]] = cells[1:]
    return rows


def literal(cell: str) -> object:
    return ast.literal_eval(cell.strip().strip("`"))


def test_preset_table_matches_the_presets():
    rows = table_rows("training.md")
    assert len(rows) >= 15
    for name, (quick, study, paper, _what) in rows.items():
        section, field = name.strip("`").split(".")
        for preset, cell in (("quick", quick), ("study", study), ("paper", paper)):
            assert getattr(getattr(PRESETS[preset], section), field) == literal(cell), f"{preset} {name}"


def test_physics_parameter_table_matches_the_defaults():
    rows = table_rows("physics.md")
    defaults = PhysicsConfig()
    documented = set()
    for name, (values, _what) in rows.items():
        fields = [f.strip().strip("`") for f in name.split("/")]
        cells = [v.strip() for v in values.split("/")]
        assert len(fields) == len(cells), name
        for field, cell in zip(fields, cells, strict=True):
            assert getattr(defaults, field) == literal(cell), field
            documented.add(field)
    assert documented == {f.name for f in dataclasses.fields(PhysicsConfig)}


def test_a_wrong_number_in_a_table_is_caught(tmp_path, monkeypatch):
    real = (DOCS / "training.md").read_text(encoding="utf-8")
    row = "| `loop.epochs` | 25 | 40 | 167 |"
    assert row in real
    (tmp_path / "training.md").write_text(real.replace(row, "| `loop.epochs` | 26 | 40 | 167 |"), encoding="utf-8")
    monkeypatch.setattr(sys.modules[__name__], "DOCS", tmp_path)
    with pytest.raises(AssertionError, match=re.escape("quick `loop.epochs`")):
        test_preset_table_matches_the_presets()
