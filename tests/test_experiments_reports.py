"""Reports from run directories written by hand: condition tables, Welch tests, curves, the paper tables."""

import json
import math
from pathlib import Path
from typing import Any

import pytest

from imagine_phys.experiments import paper, reports
from imagine_phys.experiments.aggregate import curve
from imagine_phys.experiments.reports import plot_curves, write_condition_report
from imagine_phys.experiments.runs import by_condition, by_config, find_runs, group_runs
from imagine_phys.training.config import PRESETS


def fake_run(root: Path, name: str, sr_test: list[float], *, imagination: str = "cgh", architecture: str = "ma",
             condition: str | None = None, seed: int = 0) -> Path:
    path = root / name
    path.mkdir(parents=True)
    config = PRESETS["quick"].with_overrides(imagination=imagination, architecture=architecture, seed=seed)
    (path / "config.json").write_text(json.dumps(config.to_dict()))
    rows = [{"epoch": e, "episodes": 240 * (e + 1), "sr_train": 2 * v, "sr_test": v, "sr_type5": v / 2,
             "reward_f1": 0.5, "ic_train": 100 + e, "ic_test": 10 * e, "ic_extra": e, "known_train": 20 + e,
             "known": 20 + e, "imagined": 5 * e, "imagined_test": 2 * e, "imagination_coverage": 0.1 * e,
             "imagination_precision": 0.4} for e, v in enumerate(sr_test)]
    (path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    if condition is not None:
        (path / "sweep_trial.json").write_text(json.dumps({"condition": condition, "seed": seed, "finished": True}))
    return path


@pytest.fixture
def runs_root(tmp_path: Path) -> Path:
    root = tmp_path / "sweep"
    for seed, (a, b) in enumerate([(0.1, 0.2), (0.2, 0.3), (0.15, 0.25)]):
        fake_run(root, f"none-s{seed}", [0.0, a], imagination="none", condition="none", seed=seed)
        fake_run(root, f"cgh-s{seed}", [0.0, b + 0.3], condition="cgh", seed=seed)
    (root / "_ray" / "x").mkdir(parents=True)
    (root / "_ray" / "x" / "config.json").write_text("{}")  # Ray's folders are never read as runs
    return root


def test_find_and_group_runs(runs_root: Path) -> None:
    runs = find_runs([runs_root])
    assert len(runs) == 6
    assert {k: len(v) for k, v in group_runs(runs, by_condition()).items()} == {"cgh": 3, "none": 3}
    assert set(group_runs(runs, by_config("loop.imagination"))) == {"cgh", "none"}
    assert runs[0].seed in (0, 1, 2) and runs[0].epochs_done == 2


def test_condition_report_writes_tables_tests_and_curves(runs_root: Path, tmp_path: Path) -> None:
    groups = group_runs(find_runs([runs_root]), by_condition())
    groups = {"none": groups["none"], "cgh": groups["cgh"]}
    out = tmp_path / "report"
    text = write_condition_report(groups, out, title="tiny", budget=["2 epochs"])
    assert "| none | 3 | 0.30 ± 0.10 | 0.15 ± 0.05 |" in text  # sr_train = 2 × sr_test
    assert "Welch" in text and "against `none`" in text
    data = json.loads((out / "summary.json").read_text())
    cgh = next(r for r in data["table"] if r["condition"] == "cgh")
    assert cgh["values"]["sr_test"] == pytest.approx([0.5, 0.6, 0.55])
    assert (out / "curves.png").stat().st_size > 0


def test_paper_tables_on_runs_without_checkpoints(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    for seed in range(2):
        fake_run(root, f"ma-s{seed}", [0.1, 0.6 + 0.1 * seed], seed=seed)
        fake_run(root, f"fa-s{seed}", [0.1, 0.2 + 0.1 * seed], architecture="fa", seed=seed)
    runs = find_runs([root])
    out = tmp_path / "tables"
    arch = paper.architecture_table(paper.grouped(runs, paper.architecture_label), out)
    assert "| MA | 2 |" in arch and "| FA | 2 |" in arch and "0.95 ± 0.05" in arch
    assert "p = " in arch  # a Welch test of FA against MA
    imagination = paper.imagination_table(paper.grouped(runs, paper.imagination_label), out)
    assert "cgh from epoch 4" in imagination
    discovery = paper.discovery_curves(paper.grouped(runs, paper.imagination_label), out)
    assert "imagined ∉ G_test" in discovery
    for name in ("architecture.png", "imagination_curves.png", "discovery_curves.png", "architecture.json"):
        assert (out / name).exists()


def test_plot_curves_draws_a_sem_band_and_dashed_marks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    runs = [[{"episodes": 10, "k": 1.0}, {"episodes": 20, "k": 2.0}], [{"episodes": 10, "k": 3.0},
                                                                       {"episodes": 20, "k": 4.0}]]
    c = curve(runs, "k")  # means 2 and 3, std √2, s.e.m. 1
    figures: list[Any] = []

    def keep(fig: Any, path: Path, dpi: int = 110) -> Path:
        figures.append(fig)
        return path

    monkeypatch.setattr(reports, "save_figure", keep)
    for band, spread in (("sem", 1.0), ("std", math.sqrt(2.0))):
        plot_curves({"k": {"a": c}}, tmp_path / "k.png", band=band, marks={"onset": 15.0})
        ax = figures[-1].axes[0]
        ys = ax.collections[0].get_paths()[0].vertices[:, 1]
        assert ys.min() == pytest.approx(2.0 - spread) and ys.max() == pytest.approx(3.0 + spread)
        onset = [line for line in ax.lines if line.get_label() == "onset"]
        assert len(onset) == 1 and list(onset[0].get_xdata()) == [15.0, 15.0] and onset[0].get_linestyle() == "--"
    with pytest.raises(ValueError, match="band"):
        plot_curves({"k": {"a": c}}, tmp_path / "k.png", band="iqr")
    for fig in figures:
        reports.pyplot().close(fig)
