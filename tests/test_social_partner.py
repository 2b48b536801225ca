"""The social partner: scene organisation for goals (docs/playground.md, Scene organisation) and descriptions through
grammar (docs/playground.md, Descriptions)."""

from __future__ import annotations

import numpy as np
import pytest

from grammar.descriptions import describe
from grammar.vocabulary import DEFAULT_VOCABULARY as V
from imagine_phys.envs.kinematic import KinematicBackend
from imagine_phys.scene.model import scene_from_dicts
from imagine_phys.scene.social_partner import SocialPartner

N = 600


@pytest.fixture(scope="module")
def partner():
    return SocialPartner()


def organised(partner, goal, n=N, seed=0, shuffle=False):
    scene = partner.organise_goals(np.random.default_rng(seed), [goal] * n, shuffle=shuffle)
    types = np.array(V.types_sorted)[scene.type_id]
    colors = np.array(V.colors)[scene.color_id]
    return scene, types, colors


def category(types):
    return np.vectorize(V.category_of.get)(types)


def test_grasp_goal_builds_slot0_from_words(partner):
    _, types, colors = organised(partner, "Grasp red cat")
    assert (types[:, 0] == "cat").all() and (colors[:, 0] == "red").all()
    assert len(set(types[:, 1])) > 10 and len(set(colors[:, 1])) == 3  # slots 1-2 random
    _, types, colors = organised(partner, "Grasp any animal")
    assert (category(types[:, 0]) == "animal").all() and len(set(colors[:, 0])) == 3
    _, types, colors = organised(partner, "Grasp any blue thing")
    assert (colors[:, 0] == "blue").all() and len(set(category(types[:, 0]))) == 4


def test_grow_goal_adds_the_right_supply(partner):
    _, types, _ = organised(partner, "Grow any plant")
    assert (category(types[:, 0]) == "plant").all() and (types[:, 1] == "water").all()
    _, types, _ = organised(partner, "Grow green cactus")
    assert (types[:, 0] == "cactus").all() and (types[:, 1] == "water").all()
    _, types, _ = organised(partner, "Grow red living_thing")
    assert set(category(types[:, 0])) == {"animal", "plant"} and (types[:, 1] == "water").all()
    _, types, _ = organised(partner, "Grow any animal")
    assert np.mean(types[:, 1] == "food") == pytest.approx(0.5, abs=0.07)
    assert set(types[:, 1]) == {"food", "water"}


def test_grow_without_a_name_targets_a_living_thing(partner):
    _, types, colors = organised(partner, "Grow any red thing")
    cats = category(types[:, 0])
    assert set(cats) == {"animal", "plant"} and np.mean(cats == "animal") == pytest.approx(0.5, abs=0.07)
    assert (colors[:, 0] == "red").all()
    assert (types[cats == "plant", 1] == "water").all()  # plants get water, animals food or water
    assert set(types[cats == "animal", 1]) == {"food", "water"}


def test_go_and_random_scenes_match_procedural_sampling(partner):
    for goal in ("Go top left", None):
        _, types, _ = organised(partner, goal, n=5000)
        assert np.mean(types == "food") == pytest.approx(0.1, abs=0.015)


def test_imagined_and_unknown_goals_use_the_words_they_match(partner):
    _, types, colors = organised(partner, "Grow red lamp")  # unachievable but meaningful
    assert (types[:, 0] == "lamp").all() and (colors[:, 0] == "red").all()
    assert set(types[:, 1]) == {"food", "water"}
    _, types, colors = organised(partner, "Grasp purple dragon cat")  # unknown words ignored
    assert (types[:, 0] == "cat").all() and len(set(colors[:, 0])) == 3
    _, types, colors = organised(partner, "Grasp blue red thing")  # the first color word wins
    assert (colors[:, 0] == "blue").all()


def test_shuffle_moves_the_goal_object(partner):
    _, types, _ = organised(partner, "Grasp red cat", shuffle=True)
    slot = np.argmax(types == "cat", axis=1)
    assert set(slot) == {0, 1, 2}


def test_organisation_is_seeded(partner):
    a, _, _ = organised(partner, "Grow any plant", seed=5)
    b, _, _ = organised(partner, "Grow any plant", seed=5)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.type_id, b.type_id)


def random_final_states(partner, n=400, seed=1):
    """Organised scenes played with random actions in a kinematic backend, clustered so contacts happen."""
    rng = np.random.default_rng(seed)
    goals = [None, "Grow any animal", "Grow any plant", "Grasp any furniture", "Grasp any supply"]
    scene = partner.organise_goals(rng, [goals[i % len(goals)] for i in range(n)])
    scene.position *= 0.35
    backend = KinematicBackend(n)
    backend.reset_arenas(np.arange(n), scene.position, scene.size, scene.kind)
    for _ in range(int(rng.integers(5, 30))):
        backend.step(rng.uniform(-1, 1, size=(n, 3)) * [0.6, 0.6, 1.0])
    return scene, backend


def test_batched_descriptions_equal_grammar_describe(partner):
    scene, b = random_final_states(partner)
    contacts = b.object_contacts()
    said = partner.describe(scene, b.agent_pos, b.held, b.obj_size, contacts)
    kinds = {"grasp": 0, "grow": 0, "extra": 0}
    for i, lists in enumerate(said):
        outcome = partner.outcome(scene, i, b.agent_pos, b.held, b.obj_size, contacts)
        assert lists == describe(outcome).as_lists()
        kinds["grasp"] += any(s.startswith("Grasp") for s in lists["train"] + lists["test"])
        kinds["grow"] += any(s.startswith("Grow") for s in lists["train"] + lists["test"])
        kinds["extra"] += bool(lists["extra"])
    assert min(kinds.values()) > 5  # every kind of description was exercised


def test_supply_on_furniture_and_on_supply_gives_attempted_grow(partner):
    scene = scene_from_dicts([
        {"type": "water", "rgb": [0.1, 0.2, 0.9], "size": 0.3, "position": [0.5, 0.5]},
        {"type": "lamp", "rgb": [0.9, 0.1, 0.1], "size": 0.3, "position": [0.5, 0.7]},
        {"type": "food", "rgb": [0.1, 0.9, 0.1], "size": 0.3, "position": [0.7, 0.5]},
    ], 3)
    b = KinematicBackend(1)
    b.reset_arenas(np.arange(1), scene.position, scene.size, scene.kind)
    lists = partner.describe(scene, b.agent_pos, b.held, b.obj_size, b.object_contacts())[0]
    assert lists["extra"] == sorted([
        "Attempted grow red lamp", "Attempted grow any lamp", "Attempted grow red furniture",
        "Attempted grow any furniture", "Attempted grow any red thing",
        "Attempted grow green food", "Attempted grow any food", "Attempted grow green supply",
        "Attempted grow any supply", "Attempted grow any green thing",
        "Attempted grow blue water", "Attempted grow any water", "Attempted grow blue supply",
        "Attempted grow any blue thing",
    ])
    assert lists["train"] == ["Go center"] and lists["test"] == []


def test_cached_descriptions_are_fresh_lists(partner):
    scene, b = random_final_states(partner, n=4)
    keys = partner.symbol_keys(scene, b.agent_pos, b.held, b.obj_size, b.object_contacts())
    first = partner.describe_keys(keys[:1])[0]
    first["train"].append("tampered")
    assert "tampered" not in partner.describe_keys(keys[:1])[0]["train"]
