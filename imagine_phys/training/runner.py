"""Running a training job into a run directory: config, metrics per epoch, checkpoints, resume, progress bar."""

from __future__ import annotations

import logging
import math
import sys
import time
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


#: Where the ``--device cuda`` error sends the user (a subsection of README.md's set-up section).
GPU_HELP = "README.md, section 'Set up on a fresh machine' > 'GPU'"


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`train`; ``epoch`` is the last checkpointed epoch (0: nothing saved), still valid."""

    def __init__(self, run_dir: Path, epoch: int) -> None:
        super().__init__(f"interrupted after epoch {epoch}")
        self.run_dir, self.epoch = run_dir, epoch


def check_device(device: str) -> None:
    """Refuse ``cuda`` when no GPU is visible, with what to do about it."""
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise RunDirError(f"--device {device} was asked for but torch sees no GPU: install a CUDA build of torch "
                          f"(see {GPU_HELP}) or use --device cpu")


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

    With ``show_progress`` and a terminal on stderr, a progress bar (on stderr); otherwise one log line per epoch.
    Ctrl-C raises :class:`TrainingInterrupted`. ``stop_after_epochs`` ends this call early (as a kill would),
    leaving a resumable run: used by tests.
    """
    check_device(config.loop.device)
    run = RunDir(out)
    resuming = resume and run.has_checkpoint()
    if resuming:
        run.remove_stale_temps()
        stored = TrainConfig.from_dict(run.read_config())
        config = stored.with_overrides(epochs=config.loop.epochs, device=config.loop.device)
    trainer = Trainer(config, run)
    loop = config.loop
    saved = 0  # the epoch of the checkpoint on disk (0: none)
    try:
        if resuming:
            restore(trainer, run, loop.device)
            if trainer.epoch > loop.epochs:
                raise RunDirError(f"--epochs {loop.epochs} is fewer than the {trainer.epoch} epochs {out} has "
                                  f"completed: pass --epochs {trainer.epoch} or more to extend it")
        run.write_config(config.to_dict(), resume=resume)  # after the checks: a refused resume changes nothing
        if resuming:
            run.truncate_metrics(trainer.epoch)
            logger.info("resumed %s at epoch %d/%d (%d episodes)", out, trainer.epoch, loop.epochs, trainer.episodes)
        saved = trainer.epoch
        rows = run.read_metrics()
        bar = show_progress and sys.stderr.isatty()
        first_epoch, started = trainer.epoch, time.perf_counter()
        with _progress(bar, loop.epochs * loop.episodes_per_epoch, trainer.episodes) as advance:
            while trainer.epoch < loop.epochs:
                row = trainer.train_epoch(progress=lambda n: advance(n, None))
                rows.append(row)
                run.append_metrics(row)
                advance(0, row)
                if trainer.epoch % loop.checkpoint_every == 0 or trainer.epoch == loop.epochs:
                    run.save_checkpoint(trainer.state_dict())
                    saved = trainer.epoch
                    plot_learning_curves(rows, run.path / CURVES_FILE)
                if not bar:
                    per_epoch = (time.perf_counter() - started) / (trainer.epoch - first_epoch)
                    logger.info(epoch_line(row, loop.epochs, per_epoch * (loop.epochs - trainer.epoch)))
                if on_epoch is not None:
                    on_epoch(trainer, row)
                if stop_after_epochs is not None and trainer.epoch - first_epoch >= stop_after_epochs:
                    break
    except KeyboardInterrupt:
        raise TrainingInterrupted(run.path, saved) from None
    finally:
        trainer.close()
    return rows


def epoch_line(row: dict[str, Any], epochs: int, eta_seconds: float) -> str:
    """One log line per epoch: ``epoch N/M  SR train ..  test ..  reward F1 ..  epoch 12.3 s  ETA 4m05s``."""
    return (f"epoch {row['epoch']}/{epochs}  SR train {_fmt(row.get('sr_train'))}  test {_fmt(row.get('sr_test'))}  "
            f"reward F1 {_fmt(row.get('reward_f1'))}  epoch {row.get('seconds', 0.0):.1f} s  "
            f"ETA {_duration(eta_seconds)}")


def _fmt(value: Any) -> str:
    return f"{value:.2f}" if isinstance(value, (int, float)) and math.isfinite(value) else "n/a"


def _duration(seconds: float) -> str:
    minutes, secs = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"


class _progress:
    """A rich progress bar on stderr over episodes showing the last SR and reward F1 (a no-op when disabled)."""

    def __init__(self, enabled: bool, total: int, completed: int) -> None:
        self.enabled, self.total, self.completed = enabled, total, completed

    def __enter__(self) -> Callable[[int, dict[str, Any] | None], None]:
        if not self.enabled:
            return lambda n, row: None
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.bar = Progress(TextColumn("[bold]train"), BarColumn(), MofNCompleteColumn(), TextColumn("episodes"),
                            TimeRemainingColumn(), TextColumn("{task.fields[status]}"),
                            console=Console(stderr=True))
        self.bar.start()
        self.task = self.bar.add_task("train", total=self.total, completed=self.completed, status="")

        def advance(n: int, row: dict[str, Any] | None) -> None:
            status = None
            if row is not None:
                status = (f"epoch {row['epoch']}  SR train {_fmt(row.get('sr_train'))}  "
                          f"test {_fmt(row.get('sr_test'))}  reward F1 {_fmt(row.get('reward_f1'))}")
            fields: dict[str, Any] = {"status": status} if status else {}  # no status: keep the last one shown
            self.bar.update(self.task, advance=n, **fields)

        return advance

    def __exit__(self, *exc: object) -> None:
        if self.enabled:
            self.bar.stop()


def restore(trainer: Trainer, run: RunDir, device: str) -> None:
    """Load ``run``'s checkpoint into ``trainer``; a checkpoint that does not fit the config is a RunDirError."""
    state = run.load_checkpoint(map_location=device)
    try:
        trainer.load_state_dict(state)
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise RunDirError(f"{run.checkpoint_path} does not fit {run.path / 'config.json'} "
                          f"({type(err).__name__}: {str(err)[:160]}); restore the pair, or train into a new --out") \
            from None


def load_trainer(run_dir: str | Path, device: str = "cpu") -> Trainer:
    """A trainer restored from a run directory's checkpoint (for evaluation and recording)."""
    run = RunDir(run_dir)
    config = TrainConfig.from_dict(run.read_config()).with_overrides(device=device)
    check_device(device)
    trainer = Trainer(config, run)
    try:
        restore(trainer, run, device)
    except BaseException:
        trainer.close()
        raise
    return trainer
