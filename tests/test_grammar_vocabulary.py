"""The vocabulary is one table: everything else grows with it (docs/language.md, Vocabulary)."""

from __future__ import annotations

import subprocess
import sys
from collections import Counter

import pytest

from grammar.descriptions import ObjectOutcome, Outcome, describe
from grammar.goals import achievable_goals, extra_strings, parse
from grammar.split import make_split
from grammar.vocabulary import DEFAULT_VOCABULARY as V


def test_default_vocabulary_sizes() -> None:
    assert len(V.types) == 32 and len(V.names) == 37 and len(V.growable_names) == 23
    assert V.names_of("cat") == ("cat", "animal", "living_thing")
    assert V.names_of("lamp") == ("lamp", "furniture")
    assert V.types_sorted == tuple(sorted(V.types))
    assert {"grasp", "any", "thing", "top", "left", "living_thing"} <= set(V.words)


def test_a_new_animal_grows_every_derived_list() -> None:
    v = V.with_type("animal", "zebra")
    assert "zebra" not in V.types  # the default is untouched
    assert v.names_of("zebra") == ("zebra", "animal", "living_thing")
    assert len(v.names) == len(V.names) + 1 and "zebra" in v.growable_names
    assert set(v.words) - set(V.words) == {"zebra"}
    goals = {str(g) for g in achievable_goals(v)}
    new = goals - {str(g) for g in achievable_goals()}
    assert new == {f"{p} {c} zebra" for p in ("Grasp", "Grow") for c in ("red", "blue", "green", "any")}
    assert len(goals) == 263
    split = make_split(v)
    assert new <= set(split.train) and len(split.test) == 64
    assert parse("Grow any zebra", v).is_achievable(v)
    d = describe(Outcome((ObjectOutcome("zebra", "blue", 0.1, 0.3, True),), (0.0, 0.0)), v)
    assert {"Grasp blue zebra", "Grow any zebra", "Grow blue animal", "Grasp any blue thing"} <= d.goals
    with pytest.raises(KeyError):
        describe(Outcome((ObjectOutcome("zebra", "blue", 0.1, 0.1, True),), (0.0, 0.0)))


def test_a_new_plant_is_held_out_for_growing() -> None:
    v = V.with_type("plant", "fern")
    split = make_split(v)
    assert len(split.test_by_type["type5"]) == 48
    assert {f"Grow {c} fern" for c in ("red", "blue", "green", "any")} <= set(split.test_by_type["type5"])
    assert "Grasp red fern" in split.train
    assert Counter(g.split()[0] for g in split.train) == {"Go": 9, "Grasp": 140, "Grow": 46}


def test_a_new_furniture_adds_extra_strings() -> None:
    v = V.with_type("furniture", "shelf")
    extra = set(extra_strings(v))
    assert extra - set(extra_strings()) == {f"Attempted grow {c} shelf" for c in ("red", "blue", "green", "any")}
    d = describe(Outcome((ObjectOutcome("water", "red", 0.1, 0.1), ObjectOutcome("shelf", "green", 0.2, 0.2)),
                         (0.0, 0.0), frozenset({(0, 1)})), v)
    assert "Attempted grow green shelf" in d.extra
    assert not parse("Grow red shelf", v).is_achievable(v)


def test_grammar_is_pure_python() -> None:
    code = (
        "import sys, grammar.vocabulary, grammar.goals, grammar.split, grammar.descriptions, grammar.imagination; "
        "print('numpy' in sys.modules)"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "False"
