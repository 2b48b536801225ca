"""G_A, the train/test split of Table 1, the extra strings, and the goal parser
(docs/language.md, Goal grammar; docs/language.md, Train/test split)."""

from __future__ import annotations

from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grammar.goals import Goal, GoalError, achievable_goals, extra_strings, parse
from grammar.split import TYPE_NAMES, generalization_type, make_split
from grammar.vocabulary import DEFAULT_VOCABULARY as V

# Written out from the paper's Supplementary Table 1 (docs/language.md, Generalisation types), not derived from the
# vocabulary.
COLORS_ANY = ("red", "blue", "green", "any")
SPEC_TABLE_1: dict[str, list[str]] = {
    "type1": ["Grasp blue door", "Grasp green dog", "Grasp red tree", "Grow green dog"],
    "type2": [f"{p} {c} flower" for p in ("Grasp", "Grow") for c in COLORS_ANY],
    "type3": [f"Grasp {c} animal" for c in COLORS_ANY],
    "type4": [f"Grasp {c} fly" for c in COLORS_ANY],
    "type5": [
        f"Grow {c} {n}"
        for c in COLORS_ANY
        for n in (
            "cactus", "carnivorous", "tree", "bush", "grass", "algae", "tea", "rose", "bonsai", "plant",
            "living_thing",
        )
    ],
}


def test_achievable_goal_counts() -> None:
    goals = [str(g) for g in achievable_goals()]
    assert len(goals) == len(set(goals)) == 255
    assert Counter(g.split()[0] for g in goals) == {"Go": 9, "Grasp": 151, "Grow": 95}


def test_split_counts() -> None:
    split = make_split()
    assert len(split.train) == 191 and len(split.test) == 64
    assert {t: len(split.test_by_type[t]) for t in TYPE_NAMES} == {
        "type1": 4, "type2": 8, "type3": 4, "type4": 4, "type5": 44,
    }
    assert Counter(g.split()[0] for g in split.train) == {"Go": 9, "Grasp": 136, "Grow": 46}
    assert set(split.train).isdisjoint(split.test)
    assert set(split.train) | set(split.test) == {str(g) for g in achievable_goals()}


def test_extra_string_count() -> None:
    extra = extra_strings()
    assert len(extra) == len(set(extra)) == 59
    assert all(s.startswith("Attempted grow ") for s in extra)
    assert {"Attempted grow red lamp", "Attempted grow any supply", "Attempted grow any green thing"} <= set(extra)
    assert not set(extra) & {str(g) for g in achievable_goals()}


@pytest.mark.parametrize("kind", TYPE_NAMES)
def test_table_1_goals_have_their_type(kind: str) -> None:
    split = make_split()
    for goal in SPEC_TABLE_1[kind]:
        assert generalization_type(goal) == kind, goal
        assert split.type_of(goal) == kind, goal
    assert sorted(split.test_by_type[kind]) == sorted(SPEC_TABLE_1[kind])


def test_table_1_edge_cases() -> None:
    assert generalization_type("Grow red tree") == "type5"  # not type1
    assert generalization_type("Grow any flower") == "type2"  # not type5
    assert generalization_type("Grow any living_thing") == "type5"
    assert generalization_type("Grasp any living_thing") is None
    assert generalization_type("Grow green animal") is None
    assert generalization_type("Go top left") is None
    assert not any("flower" in g for g in make_split().train)


def test_every_goal_of_g_a_round_trips() -> None:
    for goal in achievable_goals():
        text = str(goal)
        assert str(parse(text)) == text
        assert parse(text) == goal


GOALS = st.one_of(
    st.builds(lambda z: Goal("Go", None, z), st.sampled_from(V.zones)),
    st.builds(Goal, st.sampled_from(("Grasp", "Grow")), st.sampled_from((*V.colors, "any")), st.sampled_from(V.names)),
    st.builds(lambda p, c: Goal(p, c, "thing"), st.sampled_from(("Grasp", "Grow")), st.sampled_from(V.colors)),
)


@settings(max_examples=200, deadline=None)
@given(GOALS)
def test_parse_inverts_str(goal: Goal) -> None:
    assert parse(str(goal)) == goal
    assert str(parse(str(goal))) == str(goal)
    assert goal.words == tuple(str(goal).lower().split())


def test_unachievable_goals_parse() -> None:
    goal = parse("Grow red lamp")
    assert not goal.is_achievable()
    assert parse("Grow any red thing").is_achievable()
    assert parse("Grow any living_thing").is_achievable()


@pytest.mark.parametrize(
    ("text", "word", "expected"),
    [
        ("Grasp purple cat", "purple", ["red", "blue", "green", "any"]),
        ("Jump red cat", "Jump", ["Go", "Grasp", "Grow"]),
        ("Grasp red unicorn", "unicorn", ["dog", "flower", "living_thing", "supply"]),
        ("Go middle", "middle", ["center", "top left", "bottom right"]),
        ("Grasp any purple thing", "purple", ["red", "blue", "green"]),
        ("Grasp any red cat", "cat", ["thing"]),
    ],
)
def test_parse_errors_name_the_word_and_what_was_expected(text: str, word: str, expected: list[str]) -> None:
    with pytest.raises(GoalError) as error:
        parse(text)
    message = str(error.value)
    assert repr(word) in message and repr(text) in message
    assert all(e in message for e in expected)


def test_parse_error_message_for_a_color() -> None:
    expected = "unknown word 'purple' in 'Grasp purple cat': colors are red, blue, green, any"
    with pytest.raises(GoalError) as error:
        parse("Grasp purple cat")
    assert str(error.value) == expected


@pytest.mark.parametrize("text", ["", "Grasp", "Grasp red", "Grasp red cat dog", "Go left top", "Grow red thing"])
def test_malformed_goals_are_rejected(text: str) -> None:
    with pytest.raises(GoalError):
        parse(text)
