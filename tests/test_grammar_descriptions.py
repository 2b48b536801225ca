"""The social partner's descriptions of outcomes (docs/playground.md, Descriptions)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grammar.descriptions import ObjectOutcome, Outcome, describe, goal_satisfied, zones_of
from grammar.goals import Goal, achievable_goals, extra_strings
from grammar.split import make_split
from grammar.vocabulary import DEFAULT_VOCABULARY as V

CENTER = (0.0, 0.0)


def _obj(kind: str, color: str, *, held: bool = False, grown: bool = False) -> ObjectOutcome:
    return ObjectOutcome(kind, color, 0.1, 0.2 if grown else 0.1, held)


def test_held_red_water_and_grown_red_cat() -> None:
    outcome = Outcome((_obj("water", "red", held=True), _obj("cat", "red", grown=True)), CENTER)
    d = describe(outcome)
    assert d.train == {
        "Go center",
        "Grasp red water", "Grasp any water", "Grasp red supply", "Grasp any supply", "Grasp any red thing",
        "Grow red cat", "Grow any cat", "Grow red animal", "Grow any animal", "Grow any red thing",
    }
    assert d.test == {"Grow red living_thing", "Grow any living_thing"}
    assert d.extra == set()


def test_held_green_dog_gives_type_1_and_type_3_test_goals() -> None:
    d = describe(Outcome((_obj("dog", "green", held=True),), (0.5, 0.5)))
    assert d.train == {
        "Go top", "Go right", "Go top right",
        "Grasp any dog", "Grasp green living_thing", "Grasp any living_thing", "Grasp any green thing",
    }
    assert d.test == {"Grasp green dog", "Grasp green animal", "Grasp any animal"}


def test_grown_blue_flower_is_all_test_but_the_thing_goal() -> None:
    d = describe(Outcome((_obj("flower", "blue", grown=True),), CENTER))
    assert d.train == {"Go center", "Grow any blue thing"}
    assert d.test == {
        "Grow blue flower", "Grow any flower", "Grow blue plant", "Grow any plant", "Grow blue living_thing",
        "Grow any living_thing",
    }


def test_held_furniture_has_five_strings() -> None:
    d = describe(Outcome((_obj("lamp", "green", held=True), _obj("cow", "red")), CENTER))
    assert d.goals == {
        "Go center", "Grasp green lamp", "Grasp any lamp", "Grasp green furniture", "Grasp any furniture",
        "Grasp any green thing",
    }


def test_growth_must_exceed_epsilon() -> None:
    tiny = ObjectOutcome("cat", "red", 0.1, 0.1005)
    assert describe(Outcome((tiny,), CENTER)).goals == {"Go center"}
    grown = ObjectOutcome("cat", "red", 0.1, 0.1015)
    assert "Grow red cat" in describe(Outcome((grown,), CENTER)).goals


def test_grown_furniture_is_a_rule_bug() -> None:
    with pytest.raises(RuntimeError, match="Grow red lamp"):
        describe(Outcome((_obj("lamp", "red", grown=True),), CENTER))


def test_supply_on_furniture_is_extra() -> None:
    outcome = Outcome((_obj("food", "red"), _obj("sofa", "blue"), _obj("dog", "green")), CENTER, frozenset({(0, 1)}))
    d = describe(outcome)
    assert d.extra == {
        "Attempted grow blue sofa", "Attempted grow any sofa", "Attempted grow blue furniture",
        "Attempted grow any furniture", "Attempted grow any blue thing",
    }
    assert d.goals == {"Go center"}


def test_supply_on_supply_counts_as_extra_both_ways() -> None:
    outcome = Outcome((_obj("food", "red"), _obj("water", "blue")), CENTER, frozenset({(0, 1)}))
    assert describe(outcome).extra == {
        "Attempted grow red food", "Attempted grow any food", "Attempted grow red supply",
        "Attempted grow any supply", "Attempted grow any red thing",
        "Attempted grow blue water", "Attempted grow any water", "Attempted grow blue supply",
        "Attempted grow any blue thing",
    }


def test_supply_on_living_thing_is_not_extra() -> None:
    outcome = Outcome((_obj("water", "red"), _obj("cat", "blue")), CENTER, frozenset({(0, 1)}))
    assert describe(outcome).extra == set()


@pytest.mark.parametrize(
    ("position", "zones"),
    [
        ((0.0, 0.0), {"center"}),
        ((0.05, 0.05), {"center"}),
        ((-0.05, -0.05), {"center"}),
        ((0.0500001, 0.0), {"center", "right"}),
        ((-0.0500001, 0.0), {"center", "left"}),
        ((0.0, 0.0500001), {"center", "top"}),
        ((0.0, -0.0500001), {"center", "bottom"}),
        ((0.25, 0.25), {"top", "right"}),
        ((0.2499999, 0.2499999), {"center", "top", "right"}),
        ((0.2500001, 0.2500001), {"top", "right", "top right"}),
        ((-0.2500001, 0.2500001), {"top", "left", "top left"}),
        ((-0.2500001, -0.2500001), {"bottom", "left", "bottom left"}),
        ((0.2500001, -0.2500001), {"bottom", "right", "bottom right"}),
        ((0.25, 0.0), {"right"}),
        ((0.0, -0.25), {"bottom"}),
        ((0.2500001, 0.25), {"top", "right"}),
    ],
)
def test_zones_at_boundaries(position: tuple[float, float], zones: set[str]) -> None:
    assert set(zones_of(*position)) == zones
    assert describe(Outcome((), position)).goals == {f"Go {z}" for z in zones}


@settings(max_examples=200, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_every_position_has_a_zone(x: float, y: float) -> None:
    assert zones_of(x, y)


@st.composite
def outcomes(draw: st.DrawFn) -> Outcome:
    n = draw(st.integers(0, 5))
    objects = []
    for _ in range(n):
        kind = draw(st.sampled_from(V.types))
        initial = draw(st.floats(0.05, 0.3))
        grows = kind in V.growable_types and draw(st.booleans())
        final = initial + draw(st.floats(0.0, 0.2)) if grows else initial
        objects.append(ObjectOutcome(kind, draw(st.sampled_from(V.colors)), initial, final))
    held = draw(st.one_of(st.none(), st.integers(0, n - 1))) if n else None
    if held is not None:
        o = objects[held]
        objects[held] = ObjectOutcome(o.type, o.color, o.initial_size, o.final_size, True)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    contacts = draw(st.frozensets(st.sampled_from(pairs))) if pairs else frozenset()
    position = (draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0)))
    return Outcome(tuple(objects), position, contacts)


@settings(max_examples=150, deadline=None)
@given(outcomes())
def test_random_outcomes_are_described_inside_g_a_and_extra(outcome: Outcome) -> None:
    split = make_split()
    d = describe(outcome)
    assert d.train <= set(split.train)
    assert d.test <= set(split.test)
    assert d.extra <= set(extra_strings())
    assert d.goals, "every outcome has at least one Go goal"
    for goal in achievable_goals():
        assert goal_satisfied(goal, outcome) == (str(goal) in d.goals), str(goal)


def _outcome_for(goal: Goal) -> Outcome:
    if goal.predicate == "Go":
        x = -0.5 if "left" in goal.target else 0.5 if "right" in goal.target else 0.0
        y = 0.5 if "top" in goal.target else -0.5 if "bottom" in goal.target else 0.0
        return Outcome((), (x, y))
    color = "green" if goal.color == "any" else goal.color
    candidates = V.types if goal.target == "thing" else V.types_named(goal.target)
    if goal.predicate == "Grow":
        candidates = [t for t in candidates if t in V.growable_types]
    grasped = goal.predicate == "Grasp"
    return Outcome((_obj(candidates[0], color, held=grasped, grown=not grasped),), (0.9, -0.9))


def test_every_goal_of_g_a_is_produced_by_some_outcome() -> None:
    produced: set[str] = set()
    for goal in achievable_goals():
        goals = describe(_outcome_for(goal)).goals
        assert str(goal) in goals
        produced |= goals
    assert produced == {str(g) for g in achievable_goals()}
