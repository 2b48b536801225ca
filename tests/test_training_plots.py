"""The learning-curve figure of a run (``imagine_phys.training.plots``): a 2×2 PNG from the metrics rows, rows that
lack a metric included."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg

from imagine_phys.training.plots import CURVES_FILE, plot_learning_curves


def test_learning_curves_png(tmp_path: Path) -> None:
    rows = [{"episodes": 100 * (i + 1), "sr_train": 0.1 * i, "sr_test": 0.05 * i, "sr_type1": 0.2, "reward_f1": 0.5,
             "known_train": 10 + i} for i in range(4)]
    rows.append({"episodes": 500})  # an epoch without evaluation: its metrics are missing
    (tmp_path / "run").mkdir()
    path = plot_learning_curves(rows, tmp_path / "run" / CURVES_FILE)
    assert path == tmp_path / "run" / CURVES_FILE
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = mpimg.imread(path)
    assert image.shape[:2] == (700, 1100)  # figsize (11, 7) at 100 dpi
    assert image[..., :3].std() > 0.05  # something was drawn
