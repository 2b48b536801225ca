"""scripts/compare_with_original.py without the authors' code: the missing-path error, loading a module that imports
old gym and pygame, the sampled scenes and actions, divergence detection and growth counts."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from script_loader import load_script

from imagine_phys.scene.kinds import Kind, kind_of

script = load_script("compare_with_original")


def test_missing_original_says_how_to_get_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "result.json"
    assert script.main(["--original", str(tmp_path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path) in err and "src/playground_env/playgroundnavv1.py" in err
    assert "git clone https://github.com/flowersteam/Imagine" in err
    assert not out.exists()


@pytest.fixture
def fake_original(tmp_path: Path) -> Iterator[Path]:
    """A stand-in checkout whose env module imports gym, gym.spaces and pygame as the original does."""
    package = tmp_path / "src" / "playground_env"
    package.mkdir(parents=True)
    (tmp_path / "src" / "__init__.py").write_text("")
    (package / "__init__.py").write_text("")
    (package / "playgroundnavv1.py").write_text(
        "import gym\nfrom gym import spaces\nimport pygame\n"
        "class PlayGroundNavigationV1(gym.Env):\n"
        "    box = spaces.Box(low=[0.0, 0.0], high=[1.0, 2.0])\n")
    yield tmp_path
    for name in [n for n in sys.modules if n == "src" or n.startswith("src.")]:
        del sys.modules[name]


def test_original_loads_with_stubs_that_do_not_leak(fake_original: Path) -> None:
    before = {name: sys.modules.get(name) for name in ("gym", "gym.spaces", "pygame")}
    env_class = script.load_original(script.find_original(fake_original))
    assert env_class.__name__ == "PlayGroundNavigationV1"
    assert env_class.box.contains(np.array([0.5, 1.5])) and not env_class.box.contains(np.array([0.5, 2.5]))
    assert {name: sys.modules.get(name) for name in before} == before
    assert str(fake_original) not in sys.path


def test_scenes_and_actions_are_seeded_and_exercise_every_kind() -> None:
    scenes = script.sample_scenes(np.random.default_rng(0), 400)
    again = script.sample_scenes(np.random.default_rng(0), 400)
    np.testing.assert_array_equal(scenes.pos, again.pos)
    assert scenes.types == again.types
    assert set(scenes.kinds.ravel()) == set(Kind)
    pairs = [(t, k) for row_t, row_k in zip(scenes.types, scenes.kinds, strict=True)
             for t, k in zip(row_t, row_k, strict=True)]
    assert all(kind_of(t) == k for t, k in pairs)
    assert len({t for row in scenes.types for t in row}) > 20  # types vary within a kind
    assert np.all(np.abs(scenes.pos) <= script.POSITION_RANGE)
    assert np.all((scenes.size >= 0.2) & (scenes.size <= 0.3))
    actions = script.sample_actions(np.random.default_rng(1), 200, 50)
    assert actions.shape == (200, 50, 3) and np.all(np.abs(actions) <= 1.0)
    assert 0.72 < np.mean(actions[..., 2] > 0) < 0.78  # closed on 3 steps in 4
    assert 0.27 < np.mean(np.all(actions[..., :2] == 0, axis=-1)) < 0.33  # standing still


def test_first_divergences_finds_episode_step_and_quantity() -> None:
    rng = np.random.default_rng(2)
    scenes = script.sample_scenes(rng, 8)
    ours = script.run_backend(scenes, script.sample_actions(rng, 8, 10))
    assert script.first_divergences(ours, ours) == []
    size, held, agent = ours.size.copy(), ours.held.copy(), ours.agent.copy()
    size[3, 7:, 1] = np.nextafter(size[3, 7:, 1], 1.0)  # one ulp from step 7 on
    held[3, 9] = 2 if held[3, 9] != 2 else 1  # later: not the first divergence
    held[5, 2] = 0 if held[5, 2] != 0 else -1
    agent[5, 2, 0] += 0.5
    found = script.first_divergences(ours, replace(ours, size=size, held=held, agent=agent))
    assert [(f["episode"], f["step"], f["differs"]) for f in found] == [
        (3, 7, ["sizes"]), (5, 2, ["agent position", "held slot"])]
    assert 0 < found[0]["largest_difference"] < 1e-15 and found[1]["largest_difference"] == pytest.approx(0.5)


def test_growth_counts_tell_carried_supply_growth() -> None:
    kinds = np.array([[Kind.ANIMAL, Kind.FOOD, Kind.PLANT]], dtype=np.int64)
    size = np.array([[[0.2, 0.2, 0.2], [0.24, 0.2, 0.2], [0.28, 0.2, 0.24], [0.28, 0.2, 0.28]]])
    held = np.array([[-1, -1, 1, 1]])  # food held after steps 2 and 3
    trajectory = script.Trajectory(np.zeros((1, 4, 2)), np.zeros((1, 4, 3, 2)), size, held)
    # growths: animal at steps 1 (nothing held) and 2 (food held: carried), plant at 2 and 3 (food does not feed it)
    assert script.growth_counts(trajectory, kinds) == (4, 1)
