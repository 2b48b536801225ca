"""Running a training job into a run directory: config, metrics per epoch, checkpoints, resume, progress bar."""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from imagine_phys.training.config import TrainConfig
from imagine_phys.training.loop import Trainer
from imagine_phys.training.plots import CURVES_FILE, plot_learning_curves
from imagine_phys.training.run_dir import RunDir, RunDirError

logger = logging.getLogger(__name__)
EpochCallback = Callable[[Trainer, dict[str, Any]], None]


def check_device(device: str) -> None:
    """Refuse ``cuda`` when no GPU is visible, with what to do about it."""
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise RunDirError("--device cuda was asked for but torch sees no GPU: install a CUDA build of torch "
                          "(see README, 'GPU') or use --device cpu")


def train(
    config: TrainConfig,
    out: str | Path,
    *,
    resume: bool = False,
    show_progress: bool = True,
    on_epoch: EpochCallback | None = None,
    stop_after_epochs: int | None = None,
) -> list[dict[str, Any]]:
    """Train into run directory ``out`` (resuming from its checkpoint when ``resume``); returns all metric rows.

    ``stop_after_epochs`` ends this call early (as a kill would), leaving a resumable run: used by tests.
    """
    check_device(config.loop.device)
    run = RunDir(out)
    if resume and run.has_checkpoint():
        stored = TrainConfig.from_dict(run.read_config())
        config = stored.with_overrides(epochs=config.loop.epochs, device=config.loop.device)
    run.write_config(config.to_dict(), resume=resume)
    trainer = Trainer(config, run)
    if resume and run.has_checkpoint():
        trainer.load_state_dict(run.load_checkpoint())
        run.truncate_metrics(trainer.epoch)
        logger.info("resumed %s at epoch %d (%d episodes)", out, trainer.epoch, trainer.episodes)
    rows = run.read_metrics()
    loop = config.loop
    done_here = 0
    try:
        with _progress(show_progress, loop.epochs * loop.episodes_per_epoch, trainer.episodes) as advance:
            while trainer.epoch < loop.epochs:
                row = trainer.train_epoch(progress=lambda n: advance(n, None))
                rows.append(row)
                run.append_metrics(row)
                advance(0, row)
                if trainer.epoch % loop.checkpoint_every == 0 or trainer.epoch == loop.epochs:
                    run.save_checkpoint(trainer.state_dict())
                    plot_learning_curves(rows, run.path / CURVES_FILE)
                if on_epoch is not None:
                    on_epoch(trainer, row)
                done_here += 1
                if stop_after_epochs is not None and done_here >= stop_after_epochs:
                    break
    finally:
        trainer.close()
    return rows


class _progress:
    """A rich progress bar over episodes showing the last SR and reward F1 (a no-op when disabled)."""

    def __init__(self, enabled: bool, total: int, completed: int) -> None:
        self.enabled, self.total, self.completed = enabled, total, completed

    def __enter__(self) -> Callable[[int, dict[str, Any] | None], None]:
        if not self.enabled:
            return lambda n, row: None
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.bar = Progress(TextColumn("[bold]train"), BarColumn(), MofNCompleteColumn(), TextColumn("episodes"),
                            TimeRemainingColumn(), TextColumn("{task.fields[status]}"))
        self.bar.start()
        self.task = self.bar.add_task("train", total=self.total, completed=self.completed, status="")

        def advance(n: int, row: dict[str, Any] | None) -> None:
            status = None
            if row is not None:
                status = (f"epoch {row['epoch']}  SR train {row.get('sr_train', float('nan')):.2f}  "
                          f"test {row.get('sr_test', float('nan')):.2f}  reward F1 {row['reward_f1']:.2f}")
            self.bar.update(self.task, advance=n, **({"status": status} if status else {}))

        return advance

    def __exit__(self, *exc: object) -> None:
        if self.enabled:
            self.bar.stop()


def load_trainer(run_dir: str | Path, device: str = "cpu") -> Trainer:
    """A trainer restored from a run directory's checkpoint (for evaluation and recording)."""
    run = RunDir(run_dir)
    config = TrainConfig.from_dict(run.read_config()).with_overrides(device=device)
    trainer = Trainer(config, run)
    trainer.load_state_dict(run.load_checkpoint(map_location=device))
    return trainer
