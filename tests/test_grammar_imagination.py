"""Goal imagination: CGH worked by hand, its invariants, the variants and determinism
(docs/language.md, Goal imagination)."""

from __future__ import annotations

import json
import random
import subprocess
import sys

import pytest

import grammar.imagination as imagination
from grammar.imagination import (
    METHODS,
    ConstructionGrammar,
    GoalImaginer,
    Method,
    coverage_precision,
    differing_words,
    edit_distance,
    imagine_cgh,
    merge_equivalence,
    tokens,
)
from grammar.split import make_split

SPLIT = make_split()
TRAIN, TEST = list(SPLIT.train), set(SPLIT.test)
TRAIN_WORDS = {w for g in TRAIN for w in g.split()}
TRAIN_LENGTHS = {len(g.split()) for g in TRAIN}


def _one_shot(method: str, seed: int = 0) -> tuple[str, ...]:
    return GoalImaginer(method, seed=seed).update(TRAIN)


def test_edit_distance_pads_the_shorter_sentence() -> None:
    assert edit_distance(tokens("Grasp red cat"), tokens("Grasp red cat")) == 0
    assert edit_distance(tokens("Grasp red cat"), tokens("Grow red dog")) == 2
    assert edit_distance(tokens("Go top"), tokens("Go top left")) == 1
    assert edit_distance(tokens("Go left"), tokens("Go top left")) == 2  # not an alignment-based distance
    assert edit_distance(tokens("Grasp any cat"), tokens("Grasp any red thing")) == 2
    assert differing_words(tokens("Go top"), tokens("Go top left")) == ("", "left")
    with pytest.raises(ValueError):
        differing_words(tokens("Go top"), tokens("Go bottom left"))


def test_cgh_worked_example() -> None:
    # Sorted: "Grasp blue cat" (template), "Grasp red cat" (distance 1 → {blue, red}), "Grasp red dog" (distance 2
    # → template), "Grow red cat" (distance 2 from both → template). cat/dog are never paired with a template.
    known = ["Grow red cat", "Grasp red dog", "Grasp red cat", "Grasp blue cat"]
    grammar = ConstructionGrammar()
    for goal in sorted(known):
        grammar.add(goal)
    assert grammar.templates == [tokens("Grasp blue cat"), tokens("Grasp red dog"), tokens("Grow red cat")]
    assert grammar.equivalences == [frozenset({"blue", "red"})]
    assert imagine_cgh(known) == ("Grasp blue dog", "Grow blue cat")


def test_cgh_worked_example_with_zones() -> None:
    # "Go bottom" template; "Go top" → {bottom, top}; "Go top left" is 2 from "Go bottom" → template.
    assert imagine_cgh(["Go top", "Go bottom", "Go top left"]) == ("Go bottom left",)
    # Same words, but {left, top}: every substitution in "Go top left" repeats a word, so nothing is imagined.
    assert imagine_cgh(["Go top", "Go left", "Go top left"]) == ()


def test_padding_never_becomes_a_word() -> None:
    grammar = ConstructionGrammar()
    grammar.add("Go top left")
    grammar.add("Go top")  # distance 1 to the template, but the other "word" is padding
    assert grammar.templates == [tokens("Go top left")]
    assert grammar.equivalences == []
    assert grammar.generate() == ()


def test_merge_is_a_true_union() -> None:
    sets = [frozenset("ab"), frozenset("cd"), frozenset("ef")]
    assert merge_equivalence(sets, "b", "c") == [frozenset("ef"), frozenset("abcd")]
    assert merge_equivalence(sets, "a", "b") == [frozenset("cd"), frozenset("ef"), frozenset("ab")]
    assert merge_equivalence(sets, "x", "y") == [*sets, frozenset("xy")]


UNION_KNOWN = ["k x s", "k y s", "m c t", "m d t", "m x t"]  # {x, y}, then {c, d}, then "m x t" bridges x ~ c


def test_cgh_keeps_every_word_when_sets_merge() -> None:
    grammar = ConstructionGrammar()
    for goal in UNION_KNOWN:
        grammar.add(goal)
    assert grammar.equivalences == [frozenset({"c", "d", "x", "y"})]
    assert set(imagine_cgh(UNION_KNOWN)) == {"k c s", "k d s", "m y t"}


def test_the_union_case_catches_a_dropping_merge(monkeypatch: pytest.MonkeyPatch) -> None:
    def dropping_merge(sets: list[frozenset[str]], w1: str, w2: str) -> list[frozenset[str]]:
        return [s for s in sets if w1 not in s and w2 not in s] + [frozenset({w1, w2})]

    monkeypatch.setattr(imagination, "merge_equivalence", dropping_merge)
    lost = set(imagine_cgh(UNION_KNOWN))
    assert lost != {"k c s", "k d s", "m y t"} and "k d s" not in lost


def test_cgh_on_g_train() -> None:
    imagined = imagine_cgh(TRAIN)
    assert len(imagined) == len(set(imagined))
    assert not set(imagined) & set(TRAIN)
    for goal in imagined:
        words = goal.split()
        assert len(set(words)) == len(words), goal
        assert set(words) <= TRAIN_WORDS
    coverage, precision = coverage_precision(imagined, TEST)
    assert coverage == 56 / 64  # the paper's 87.5%: every test goal but the 8 flower ones
    assert TEST - set(imagined) == set(SPLIT.test_by_type["type2"])
    assert precision == 56 / len(imagined)
    assert {"Grow red lamp", "Grasp red blue thing", "Go center left"} <= set(imagined)


def test_cgh_is_independent_of_input_order() -> None:
    expected = imagine_cgh(TRAIN)
    rng = random.Random(3)
    for _ in range(3):
        shuffled = TRAIN[:]
        rng.shuffle(shuffled)
        assert imagine_cgh(shuffled) == expected
        for method in METHODS:
            assert GoalImaginer(method, seed=5).update(shuffled) == GoalImaginer(method, seed=5).update(TRAIN)


HASH_SCRIPT = (
    "import json; from grammar.imagination import GoalImaginer, METHODS; from grammar.split import make_split; "
    "print(json.dumps({m: GoalImaginer(m, seed=2).update(set(make_split().train)) for m in METHODS}))"
)


def test_output_is_independent_of_hash_seed() -> None:
    outputs = []
    for hash_seed in ("0", "1", "4242"):
        env = {"PYTHONHASHSEED": hash_seed, "PATH": ""}
        run = subprocess.run([sys.executable, "-c", HASH_SCRIPT], env=env, capture_output=True, text=True, check=True)
        outputs.append(json.loads(run.stdout))
    assert outputs[0] == outputs[1] == outputs[2]
    assert outputs[0]["cgh"] == list(imagine_cgh(TRAIN))


def test_methods_are_named() -> None:
    assert METHODS == ("cgh", "low_coverage", "low_precision", "oracle", "random")
    assert GoalImaginer("oracle").method is Method.ORACLE and str(Method.LOW_COVERAGE) == "low_coverage"
    with pytest.raises(ValueError):
        GoalImaginer("bogus")


def test_coverage_precision() -> None:
    assert coverage_precision(["a", "b", "x"], ["a", "b", "c", "d"]) == (0.5, 2 / 3)
    assert coverage_precision([], ["a"]) == (0.0, 0.0)
    assert coverage_precision(["a", "a"], ["a"]).precision == 1.0


def test_imaginer_cgh_matches_the_pure_function() -> None:
    imaginer = GoalImaginer("cgh")
    assert imaginer.update(TRAIN) == imagine_cgh(TRAIN) == imaginer.cgh_goals == imaginer.imagined
    assert imaginer.quality() == coverage_precision(imagine_cgh(TRAIN), TEST)


def test_oracle_is_exactly_the_test_set_once_train_is_known() -> None:
    oracle = _one_shot("oracle")
    assert set(oracle) == TEST and len(oracle) == 64
    assert coverage_precision(oracle, TEST) == (1.0, 1.0)


def test_oracle_adds_flower_goals_once_cgh_has_produced_its_test_goals() -> None:
    partial = GoalImaginer("oracle").update(TRAIN[:60])
    assert set(partial) <= TEST & set(imagine_cgh(TRAIN[:60]))
    assert not any("flower" in g for g in partial)
    # Missing one train goal that adds no test goal to CGH's output: CGH is already complete, so is the oracle.
    almost = [g for g in TRAIN if g != "Grasp red cat"]
    assert TEST & set(imagine_cgh(almost)) == TEST & set(imagine_cgh(TRAIN))
    assert set(GoalImaginer("oracle").update(almost)) == TEST


@pytest.mark.parametrize("seed", range(4))
def test_low_coverage_keeps_half_of_each_class(seed: int) -> None:
    cgh = set(imagine_cgh(TRAIN))
    low = set(_one_shot("low_coverage", seed))
    assert low <= cgh
    for part in (TEST, cgh - TEST):
        n = len(cgh & part)
        assert len(low & part) in (n // 2, (n + 1) // 2)
    half = coverage_precision(cgh, TEST).coverage / 2
    assert coverage_precision(low, TEST).coverage == pytest.approx(half, abs=1 / 64)


def test_low_coverage_depends_on_the_seed() -> None:
    assert len({_one_shot("low_coverage", s) for s in range(4)}) > 1
    assert _one_shot("low_coverage", 1) == _one_shot("low_coverage", 1)


def _check_random_sentence(goal: str) -> None:
    words = goal.split()
    assert len(set(words)) == len(words), goal
    assert set(words) <= TRAIN_WORDS and len(words) in TRAIN_LENGTHS
    assert goal not in TRAIN


@pytest.mark.parametrize("seed", range(3))
def test_low_precision_adds_one_random_sentence_per_non_test_cgh_goal(seed: int) -> None:
    cgh = imagine_cgh(TRAIN)
    low = _one_shot("low_precision", seed)
    assert set(cgh) <= set(low)
    added = set(low) - set(cgh)
    assert len(added) == len(low) - len(cgh) == len(set(cgh) - TEST)
    assert not added & TEST
    for goal in added:
        _check_random_sentence(goal)
    assert coverage_precision(low, TEST).coverage == coverage_precision(cgh, TEST).coverage
    assert coverage_precision(low, TEST).precision < coverage_precision(cgh, TEST).precision


@pytest.mark.parametrize("seed", range(3))
def test_random_has_cgh_size(seed: int) -> None:
    out = _one_shot("random", seed)
    assert len(out) == len(set(out)) == len(imagine_cgh(TRAIN))
    for goal in out:
        _check_random_sentence(goal)
    assert len(set(out) & set(imagine_cgh(TRAIN))) < len(out) // 4
    assert out == _one_shot("random", seed) and out != _one_shot("random", seed + 10)


def test_rerun_as_the_known_set_grows() -> None:
    chunks = [TRAIN[i : i + 40] for i in range(0, len(TRAIN), 40)]
    imaginers = {m: GoalImaginer(m, seed=7) for m in METHODS}
    reference = ConstructionGrammar()
    known: set[str] = set()
    history: dict[str, tuple[str, ...]] = {m: () for m in METHODS}
    for chunk in chunks:
        known |= set(chunk)
        for goal in sorted(set(chunk)):
            reference.add(goal)
        for method, imaginer in imaginers.items():
            out = imaginer.update(known)  # the whole known set each time: only new goals are processed
            assert not set(out) & known
            assert imaginer.history[: len(history[method])] == history[method]  # decisions are never revised
            history[method] = imaginer.history
        cgh = imaginers["cgh"]
        assert cgh.known == tuple(reference.known)
        assert set(cgh.imagined) == set(reference.generate())
        n_cgh, cgh_test = len(cgh.history), set(cgh.history) & TEST
        assert len(imaginers["random"].history) == n_cgh
        assert len(imaginers["low_precision"].history) == n_cgh + len(set(cgh.history) - TEST)
        low_test = set(imaginers["low_coverage"].history) & TEST
        assert low_test <= cgh_test and len(low_test) in (len(cgh_test) // 2, (len(cgh_test) + 1) // 2)
        assert set(imaginers["oracle"].history) <= TEST
    assert set(imaginers["oracle"].imagined) == TEST


def test_discovered_goals_leave_the_imagined_set() -> None:
    early = [g for g in TRAIN if g != "Grasp red cat"]
    imaginer = GoalImaginer("cgh")
    assert "Grasp red cat" in imaginer.update(early)
    after = imaginer.update(TRAIN)
    assert "Grasp red cat" not in after and "Grasp red cat" in imaginer.history
    assert imaginer.update(TRAIN) == after  # no new goal: nothing changes


def test_low_precision_keeps_its_count_when_cgh_later_imagines_one_of_its_random_sentences() -> None:
    # A four-word language: random sentences of step 1 often become CGH goals at step 2.
    step1, step2 = ["c d", "a d", "b c"], ["b a", "a c"]
    collisions = 0
    for seed in range(10):
        cgh = GoalImaginer("cgh", test_goals=[], train_goals=step1 + step2)
        low = GoalImaginer("low_precision", seed=seed, test_goals=[], train_goals=step1 + step2)
        cgh.update(step1)
        low.update(step1)
        early = set(low.history) - set(cgh.history)
        cgh.update(step1 + step2)
        low.update(step1 + step2)
        collisions += bool(early & set(cgh.history))
        assert set(cgh.history) <= set(low.history)
        assert len(low.history) == 2 * len(cgh.history)  # no test goals: one random sentence per CGH goal
    assert collisions > 0
