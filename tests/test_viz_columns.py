"""Row selection for recordings (``imagine_phys.viz.columns``): rows equal to the previous one are skipped, plots
keep the ends of flat runs, and the arrow arrays are Rerun's own types."""

from __future__ import annotations

import numpy as np
import rerun as rr

from imagine_phys.viz.columns import changed_rows, plot_rows, select_rows, strips_array, text_array


def test_changed_rows_with_as_many_instances_on_every_row() -> None:
    flat = np.array([[0, 0], [1, 1], [0, 0], [1, 1], [0, 0], [2, 2], [0, 0], [2, 2]], dtype=float)  # rows A A B B
    counts = np.full(4, 2)
    assert changed_rows(flat, counts).tolist() == [True, False, True, False]
    assert changed_rows(flat, counts, first=np.array([False, True, False, False])).tolist() == [True, True, True, False]


def test_changed_rows_with_varying_counts() -> None:
    flat = np.array([[1.0], [1.0], [2.0], [2.0], [3.0], [3.0]])
    counts = np.array([1, 1, 2, 2, 0, 0])  # rows: [1], [1], [2, 2], [3, 3], [], []
    assert changed_rows(flat, counts).tolist() == [True, False, True, True, True, False]
    assert changed_rows(np.zeros((0, 2)), np.array([0])).tolist() == [True]


def test_plot_rows_keep_both_ends_of_flat_runs_within_a_group() -> None:
    values = np.array([1, 1, 1, 1, 2, 2, 2, 2])
    group = np.array([0, 0, 0, 0, 0, 0, 1, 1])
    assert plot_rows(values, group).tolist() == [True, False, False, True, True, True, True, True]


def test_select_rows_takes_whole_rows() -> None:
    flat = np.arange(10).reshape(5, 2)
    rows = np.array([True, False, True])
    instances, counts = select_rows(flat, np.array([2, 2, 1]), rows)
    np.testing.assert_array_equal(instances, [[0, 1], [2, 3], [8, 9]])
    assert counts.tolist() == [2, 1]
    instances, counts = select_rows(np.arange(6), np.array([2, 2, 2]), np.array([False, True, True]))
    assert instances.tolist() == [2, 3, 4, 5] and counts.tolist() == [2, 2]


def test_arrow_arrays_have_rerun_types_and_values() -> None:
    strips = np.arange(12, dtype=np.float32).reshape(2, 3, 2)
    arr = strips_array(strips)
    assert arr.type == rr.components.LineStrip2DBatch._ARROW_DATATYPE and len(arr) == 2
    assert arr.to_pylist() == [[[0, 1], [2, 3], [4, 5]], [[6, 7], [8, 9], [10, 11]]]
    assert len(strips_array(np.zeros((0, 5, 2)))) == 0
    texts = text_array(["Grasp red cat", "Go top"])
    assert texts.type == rr.components.TextBatch._ARROW_DATATYPE and texts.to_pylist() == ["Grasp red cat", "Go top"]
