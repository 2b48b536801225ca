"""Scene model: procedural sampling (docs/playground.md, Scene sampling), RGB boxes and color from RGB, the exact-scene
option."""

from __future__ import annotations

import numpy as np
import pytest

from grammar.vocabulary import DEFAULT_VOCABULARY as V
from imagine_phys.scene.kinds import Kind, kind_of
from imagine_phys.scene.model import (
    RGB_BOXES,
    SceneConfig,
    SceneSampler,
    color_ids_of_rgb,
    scene_from_dicts,
    scene_to_dicts,
)


def random_scenes(n: int = 4000, seed: int = 0, config: SceneConfig | None = None):
    config = config or SceneConfig()
    sampler = SceneSampler(V, config)
    rng = np.random.default_rng(seed)
    u = sampler.uniforms(rng, n)
    types = sampler.types(u)
    return sampler.build(rng, types, np.full(types.shape, -1), u)


def test_sizes_positions_and_separation():
    scene = random_scenes()
    assert ((scene.size >= 0.2) & (scene.size <= 0.3)).all()
    assert (np.abs(scene.position) <= 1.0).all()
    gaps = np.linalg.norm(scene.position[:, :, None] - scene.position[:, None], axis=-1)
    k = scene.num_objects
    gaps[:, np.arange(k), np.arange(k)] = np.inf
    assert gaps.min() >= 0.3
    assert gaps.min() < 0.35  # the constraint binds: rejection, not a grid


def test_agent_clearance_option():
    scene = random_scenes(2000, config=SceneConfig(agent_clearance=0.4))
    assert np.linalg.norm(scene.position, axis=-1).min() >= 0.4
    assert np.linalg.norm(random_scenes(2000).position, axis=-1).min() < 0.4  # the original's default: none


def test_category_then_type_frequencies():
    """Category uniform over the 5 keys (living_thing its own), type uniform within: food is 1/10, a chair 1/50."""
    scene = random_scenes(20000)
    types = np.array(V.types_sorted)[scene.type_id.ravel()]
    freq = lambda t: np.mean(types == t)  # noqa: E731
    assert freq("food") == pytest.approx(0.1, abs=0.01)
    assert freq("chair") == pytest.approx(0.02, abs=0.005)
    assert freq("cat") == pytest.approx(0.2 / 10 + 0.2 / 20, abs=0.006)
    colors = np.bincount(scene.color_id.ravel(), minlength=3) / scene.color_id.size
    assert np.allclose(colors, 1 / 3, atol=0.02)


def test_kinds_follow_types():
    scene = random_scenes(500)
    expected = [[int(kind_of(V.types_sorted[t])) for t in row] for row in scene.type_id]
    assert (scene.kind == np.array(expected)).all()
    assert set(np.unique(scene.kind)) == {int(k) for k in Kind}


def test_rgb_in_boxes_and_color_recoverable():
    scene = random_scenes(5000)
    rgb, colors = scene.rgb.reshape(-1, 3), scene.color_id.ravel()
    assert (color_ids_of_rgb(rgb) == colors).all()
    light_dark = {"light": 0, "dark": 0}
    for value, c in zip(rgb, colors, strict=True):
        name = V.colors[c]
        inside = [s for s, (lo, hi) in RGB_BOXES[name].items()
                  if (np.array(lo)[:2] <= value[:2]).all() and (value[:2] <= np.array(hi)[:2]).all()]
        assert inside, (name, value)
        light_dark[inside[0]] += 1
        if name == "red" and inside[0] == "light":
            assert abs(value[2] - value[1]) <= 0.05  # light red: B = G + U(-0.05, 0.05)
        else:
            lo, hi = RGB_BOXES[name][inside[0]]
            assert lo[2] <= value[2] <= hi[2]
    assert light_dark["light"] / len(rgb) == pytest.approx(0.5, abs=0.03)


def test_color_of_rgb_rejects_ties():
    assert color_ids_of_rgb(np.array([1.0, 0.0, 0.0])) == V.colors.index("red")
    assert color_ids_of_rgb(np.array([0.1, 0.2, 0.9])) == V.colors.index("blue")
    with pytest.raises(ValueError, match="ambiguous"):
        color_ids_of_rgb(np.array([0.5, 0.5, 0.1]))


def test_sampling_is_seeded():
    a, b, c = random_scenes(50, seed=3), random_scenes(50, seed=3), random_scenes(50, seed=4)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.rgb, b.rgb)
    assert not np.array_equal(a.position, c.position)


GOOD = [
    {"type": "cat", "rgb": [0.9, 0.1, 0.1], "size": 0.25, "position": [0.5, 0.5]},
    {"type": "water", "rgb": [0.1, 0.2, 0.9], "size": 0.2, "position": [-0.5, 0.5]},
    {"type": "lamp", "rgb": [0.1, 0.8, 0.1], "size": 0.3, "position": [0.0, -0.5]},
]


def test_scene_from_dicts_sets_objects_exactly():
    scene = scene_from_dicts(GOOD, 3)
    objects = scene.objects(0)
    assert [o.type for o in objects] == ["cat", "water", "lamp"]
    assert [o.color for o in objects] == ["red", "blue", "green"]
    assert objects[0].position == (0.5, 0.5) and objects[2].size == 0.3
    assert scene_to_dicts(scene, 0) == [{**d, "rgb": list(map(float, d["rgb"]))} for d in GOOD]
    assert scene.kind.tolist() == [[Kind.ANIMAL, Kind.WATER, Kind.FURNITURE]]


@pytest.mark.parametrize(
    ("index", "change", "field"),
    [
        (1, {"type": "unicorn"}, r"scene\[1\]\.type"),
        (0, {"rgb": [0.5, 0.5, 0.0]}, r"scene\[0\]\.rgb"),
        (0, {"rgb": [1.5, 0.0, 0.0]}, r"scene\[0\]\.rgb"),
        (2, {"rgb": "red"}, r"scene\[2\]\.rgb"),
        (2, {"size": -0.1}, r"scene\[2\]\.size"),
        (2, {"size": "big"}, r"scene\[2\]\.size"),
        (0, {"position": [2.0, 0.0]}, r"scene\[0\]\.position"),
        (0, {"position": [0.0, float("nan")]}, r"scene\[0\]\.position"),
        (1, {"color": "green"}, r"scene\[1\]\.color"),
        (1, {"colour": "blue"}, r"scene\[1\].*unknown keys \['colour'\]"),
    ],
)
def test_scene_errors_name_the_field(index, change, field):
    objects = [dict(o) for o in GOOD]
    objects[index].update(change)
    with pytest.raises(ValueError, match=field):
        scene_from_dicts(objects, 3)


def test_scene_errors_for_count_and_missing_keys():
    with pytest.raises(ValueError, match="3 objects"):
        scene_from_dicts(GOOD[:2], 3)
    with pytest.raises(ValueError, match=r"scene\[0\].*missing keys \['size'\]"):
        scene_from_dicts([{k: v for k, v in GOOD[0].items() if k != "size"}, *GOOD[1:]], 3)


def test_permute_slots_moves_every_field():
    scene = random_scenes(20)
    order = np.tile([2, 0, 1], (20, 1))
    moved = scene.permute_slots(order)
    for name in ("type_id", "color_id", "rgb", "size", "position", "kind"):
        assert np.array_equal(getattr(moved, name)[:, 0], getattr(scene, name)[:, 2])
