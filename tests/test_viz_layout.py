"""The viewer's palette helpers and default layouts (``imagine_phys.viz.palette``, ``imagine_phys.viz.blueprint``):
colours convert exactly, and each layout's views point at the entities its recordings log."""

from __future__ import annotations

import numpy as np
import pytest
import rerun.blueprint as rrb

from imagine_phys.scene.arena import ARENA_HALF_WIDTH
from imagine_phys.viz import blueprint, palette
from imagine_phys.viz.training import METRIC_GROUPS


def views(container: object) -> list[object]:
    """Every view under ``container``, depth first."""
    contents = getattr(container, "contents", None)
    if contents is None or isinstance(container, rrb.View):
        return [container]
    return [v for child in contents for v in views(child)]


def test_rgba_u8_rounds_clips_and_sets_alpha() -> None:
    out = palette.rgba_u8(np.array([[0.0, 0.5, 1.0], [-0.2, 1.3, 0.002]]), alpha=128)
    assert out.dtype == np.uint8 and out.tolist() == [[0, 128, 255, 128], [0, 255, 1, 128]]


def test_square_strip_is_a_closed_square() -> None:
    strip = palette.square_strip(1.5)
    assert strip.shape == (5, 2) and np.array_equal(strip[0], strip[-1])
    assert {tuple(p) for p in strip} == {(-1.5, -1.5), (1.5, -1.5), (1.5, 1.5), (-1.5, 1.5)}


def test_label_colour_is_pulled_towards_grey() -> None:
    np.testing.assert_allclose(palette.label_rgb(np.array([0.0, 1.0, 0.55])), [0.22, 0.82, 0.55])


def test_arena_view_shows_the_whole_arena_and_its_labels() -> None:
    view = blueprint.arena_view("world")
    assert view.origin == "/" and view.contents == ["/world/**"]
    bounds = view.properties["VisualBounds2D"]
    assert isinstance(bounds, rrb.VisualBounds2D)
    h = ARENA_HALF_WIDTH + blueprint.VIEW_MARGIN
    text = repr(bounds)
    assert f"{-h - 0.05:.2f}" in text and f"{h + 0.05:.2f}" in text


def test_episode_layout_views_the_recorder_entities_on_the_step_timeline() -> None:
    bp = blueprint.episode_blueprint()
    assert bp.time_panel.timeline == "step"
    origins = {v.origin for v in views(bp.root_container)}
    assert origins == {"/", "/episode/goal", "/episode/descriptions", "/reward", "/episode/contacts"}


@pytest.mark.parametrize("root", ["world", "episodes/world"])
def test_training_layout_has_a_view_per_metric_group_and_the_episode_panels(root: str) -> None:
    bp = blueprint.training_blueprint(root)
    assert bp.time_panel.timeline == "epoch"
    assert [tab.name for tab in bp.root_container.contents] == ["metrics", "attention", "embeddings", "episodes"]
    all_views = views(bp.root_container)
    origins = {v.origin for v in all_views}
    assert {f"/train/{group}" for group in METRIC_GROUPS} | {"/train/other"} <= origins
    assert {"/attention/alpha", "/attention/beta"} <= origins
    assert {f"/embeddings/by_{f}" for f in ("predicate", "color", "category")} <= origins
    assert [v.contents for v in all_views if v.name == "arena"] == [[f"/{root}/**"]]
