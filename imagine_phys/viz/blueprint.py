"""Default viewer layouts (Rerun blueprints) saved into our recordings."""

from __future__ import annotations

import rerun.blueprint as rrb

from imagine_phys.scene.arena import ARENA_HALF_WIDTH

#: Margin around the arena in the 2D view (room for the goal label above it and object labels below).
VIEW_MARGIN = 0.2


def arena_view(root: str = "world", name: str = "arena") -> rrb.Spatial2DView:
    """The arena, y up. The view's origin is ``/`` so that the y-flip logged on ``root`` applies (Rerun's 2D
    views draw y down and ignore view coordinates)."""
    h = ARENA_HALF_WIDTH + VIEW_MARGIN
    return rrb.Spatial2DView(  # bounds are in the view's (flipped) frame: the label above, labels below the arena
        name=name, origin="/", contents=[f"/{root}/**"],
        visual_bounds=rrb.VisualBounds2D(x_range=[-h - 0.05, h + 0.05], y_range=[-h - 0.05, h + 0.05]),
    )


def episode_panels(root: str = "world") -> rrb.Horizontal:
    """The arena beside the goal, the descriptions, the rewards and the contact events."""
    side = rrb.Vertical(
        rrb.TextDocumentView(name="goal", origin="/episode/goal"),
        rrb.TextDocumentView(name="descriptions", origin="/episode/descriptions"),
        rrb.TimeSeriesView(name="rewards", origin="/reward"),
        rrb.TextLogView(name="contacts", origin="/episode/contacts"),
        row_shares=[1, 3, 4, 2],
    )
    return rrb.Horizontal(arena_view(root), side, column_shares=[3, 2])


def episode_blueprint(root: str = "world") -> rrb.Blueprint:
    """Layout of an episode recording (``imagine-phys record``, :class:`RecordEpisodes`)."""
    return rrb.Blueprint(
        episode_panels(root),
        rrb.TimePanel(timeline="step"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def training_blueprint(root: str = "world") -> rrb.Blueprint:
    """Layout of a training recording: metric curves, attention bars, the embedding map, sampled episodes."""
    metrics = rrb.Grid(
        rrb.TimeSeriesView(name="success rate", origin="/train/sr"),
        rrb.TimeSeriesView(name="reward F1", origin="/train/reward_f1"),
        rrb.TimeSeriesView(name="interactions", origin="/train/interactions"),
        rrb.TimeSeriesView(name="goals", origin="/train/goals"),
        rrb.TimeSeriesView(name="losses", origin="/train/loss"),
        rrb.TimeSeriesView(name="other", origin="/train/other"),
    )
    attention = rrb.Grid(
        rrb.BarChartView(name="α (reward)", origin="/attention/alpha"),
        rrb.BarChartView(name="β (policy)", origin="/attention/beta"),
    )
    embeddings = rrb.Grid(
        rrb.Spatial2DView(name="by predicate", origin="/embeddings/by_predicate"),
        rrb.Spatial2DView(name="by color", origin="/embeddings/by_color"),
        rrb.Spatial2DView(name="by category", origin="/embeddings/by_category"),
    )
    return rrb.Blueprint(
        rrb.Tabs(
            rrb.Vertical(metrics, name="metrics"),
            rrb.Vertical(attention, name="attention"),
            rrb.Vertical(embeddings, name="embeddings"),
            rrb.Vertical(episode_panels(root), name="episodes"),
        ),
        rrb.TimePanel(timeline="epoch"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
