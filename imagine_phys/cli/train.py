"""``imagine-phys train``: train an IMAGINE agent into a run directory (resumable).

stdout carries one line, the final JSON summary (strict: ``null``, never ``NaN``); the progress bar and the logs go to
stderr (one line per epoch without a terminal or with ``--no-progress``). ``--resume`` continues the stored config:
a flag that contradicts it is refused, except ``--epochs`` (to extend the run) and ``--device``.

The flags that set loop fields are generated from :class:`~imagine_phys.training.loop_config.LoopConfig`
(``LOOP_FLAGS``: type, choices and help from the field); training itself is :func:`imagine_phys.training.runner.train`.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from imagine_phys.cli.common import CliError, check_writable_dir, dumps
from imagine_phys.cli.flags import FieldFlag, add_field_flags, given_fields
from imagine_phys.training.loop_config import IMAGINATION_METHODS, LoopConfig

if TYPE_CHECKING:
    from imagine_phys.training.config import TrainConfig

HELP = "Train an IMAGINE agent (HER-DDPG, learned reward, goal imagination) on a Playground backend."
#: The summary's keys (besides ``run_dir``), from the last metrics row.
SUMMARY_KEYS = ("epoch", "episodes", "sr_train", "sr_test", "reward_f1")
PRESET_NOTE = "(default: the preset's)"
#: The LoopConfig fields this command sets, in the order of ``--help``; type, choices and help come from the field.
LOOP_FLAGS = (
    FieldFlag("backend", flag="env", note="(default: kinematic)"),
    FieldFlag("imagination", choices=IMAGINATION_METHODS, note=PRESET_NOTE),
    FieldFlag("imagination_from_epoch", note=PRESET_NOTE),
    FieldFlag("reward", note=PRESET_NOTE),
    FieldFlag("epochs", note="(default: the preset's; with --resume: the stored, or more to extend)"),
    FieldFlag("episodes_per_epoch", note=PRESET_NOTE),
    FieldFlag("seed", note="(default: 0)"),
    FieldFlag("device", default="cpu", note="(default: cpu)"),
)
#: Values of ``--architecture`` (:class:`imagine_phys.agent.networks.Architecture`, which imports torch).
ARCHITECTURES = ("ma", "fa")
#: Flags --resume accepts whatever the stored config says (the others must agree with it).
RESUME_MAY_CHANGE = ("epochs", "device")
#: Flags that set the run's config → how to read the stored value back (``--resume`` refuses a different one).
STORED: dict[str, tuple[str, Any]] = {
    **{flag.dest: (flag.field, lambda c, name=flag.field: getattr(c.loop, name))
       for flag in LOOP_FLAGS if flag.field not in RESUME_MAY_CHANGE},
    "architecture": ("architecture", lambda c: str(getattr(c.ddpg.architecture, "value", c.ddpg.architecture))),
    "bf16": ("ddpg.bf16", lambda c: c.ddpg.bf16),
}
DEFAULTS = {"env": "kinematic", "preset": "quick", "seed": 0}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``train``: the LoopConfig fields of ``LOOP_FLAGS``, then what is not a loop field."""
    parser.add_argument("--preset", choices=("quick", "study", "paper"), default=None,
                        help="quick (default): learns visibly in minutes; study: the original's schedule on 24k "
                             "episodes (the imagination study, about an hour on one core); paper: the original's "
                             "hyper-parameters")
    add_field_flags(parser, LoopConfig, LOOP_FLAGS)
    parser.add_argument("--architecture", choices=ARCHITECTURES, default=None, help="policy architecture")
    parser.add_argument("--bf16", action="store_true",
                        help="bfloat16 autocast for policy/critic/reward calls: only where bf16 matmuls are native "
                             "(GPU, CPU with AMX); refused elsewhere, where it is ~50x slower than fp32")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    parser.add_argument("--out", default=None, help="run directory (default: runs/<env>-<preset>-s<seed>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its checkpoint, with its stored config")
    parser.add_argument("--record", default=None, metavar="PATH.rrd",
                        help="also record training to a Rerun file (metrics, attention, t-SNE, sampled episodes)")
    parser.add_argument("--record-every", type=int, default=5, help="epochs between recorded sample episodes")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar: one log line per epoch")


def run(args: argparse.Namespace) -> int:
    import torch

    from imagine_phys.training.run_dir import RunDir, RunDirError
    from imagine_phys.training.runner import TrainingInterrupted, check_device, train

    logging.basicConfig(level=logging.INFO, format="%(message)s")  # stderr
    if args.threads is not None and args.threads < 1:
        raise CliError(f"--threads must be at least 1; got {args.threads}")
    if args.record_every < 1:
        raise CliError(f"--record-every must be at least 1; got {args.record_every}")
    if args.record and Path(args.record).suffix != ".rrd":
        raise CliError(f"--record {args.record}: a Rerun recording ends in .rrd")
    out = args.out or "runs/{env}-{preset}-s{seed}".format(**{k: _given(args, k) for k in DEFAULTS})
    try:
        check_device(args.device)
        config = resumed_config(args, RunDir(out)) if args.resume else fresh_config(args)
    except (RunDirError, ValueError) as err:
        raise CliError(str(err)) from None
    if config.ddpg.bf16 or config.reward_model.bf16:
        from imagine_phys.precision import bf16_support

        support = bf16_support(config.loop.device)
        if not support.native:  # e.g. an AVX2-only CPU: bf16 there is ~50x slower than fp32
            raise CliError(support.refusal())
    check_writable_dir(Path(out), "--out")
    if args.record:
        check_writable_dir(Path(args.record).parent, "--record")
    if args.threads:
        torch.set_num_threads(args.threads)
    try:
        if args.record:
            from imagine_phys.viz.trainer_hooks import epoch_callback
            from imagine_phys.viz.training import TrainingRecorder

            with TrainingRecorder(args.record, every=args.record_every) as recorder:
                rows = train(config, out, resume=args.resume, show_progress=not args.no_progress,
                             on_epoch=epoch_callback(recorder))
        else:
            rows = train(config, out, resume=args.resume, show_progress=not args.no_progress)
    except RunDirError as err:
        raise CliError(str(err)) from None
    except TrainingInterrupted as stop:
        if stop.epoch:
            print(f"interrupted after epoch {stop.epoch}: rerun with --resume --out {out}", file=sys.stderr)
        else:
            print(f"interrupted before the first epoch completed (nothing saved): rerun without --resume "
                  f"to start {out} afresh", file=sys.stderr)
        return 130
    except OSError as err:
        raise CliError(f"cannot write {err.filename or out}: {err.strerror or err}; pick a writable --out") from None
    last = rows[-1] if rows else {}
    print(dumps({"run_dir": out, **{k: last.get(k) for k in SUMMARY_KEYS if k in last}}))
    return 0


def fresh_config(args: argparse.Namespace) -> TrainConfig:
    """The preset with the flags given."""
    from imagine_phys.training.config import PRESETS

    overrides = given_fields(args, LOOP_FLAGS)
    if args.architecture is not None:
        overrides["architecture"] = args.architecture
    config = PRESETS[_given(args, "preset")].with_overrides(**overrides)
    if args.bf16:
        from dataclasses import replace

        config = replace(config, ddpg=replace(config.ddpg, bf16=True),
                         reward_model=replace(config.reward_model, bf16=True))
    return config


def resumed_config(args: argparse.Namespace, run_dir: Any) -> TrainConfig:
    """The stored config with ``--epochs``/``--device``; a flag that contradicts it, or no checkpoint, is refused."""
    from imagine_phys.training.config import PRESETS, TrainConfig
    from imagine_phys.training.run_dir import CHECKPOINT_FILE, CONFIG_FILE

    if not run_dir.has_checkpoint():
        why = "no epoch of it has completed" if (run_dir.path / CONFIG_FILE).exists() else "no such run"
        raise CliError(f"--resume: {run_dir.path} has no {CHECKPOINT_FILE} to continue from ({why}); "
                       f"run without --resume to start it afresh")
    stored = TrainConfig.from_dict(run_dir.read_config())
    for flag, (name, read) in STORED.items():
        value = getattr(args, flag)
        if value is not None and value is not False and value != read(stored):
            raise CliError(f"--{flag.replace('_', '-')} {value} conflicts with the stored config of {run_dir.path} "
                           f"({name} = {read(stored)}): --resume continues the stored config, so drop the flag, or "
                           f"train a new run into another --out")
    if args.preset is not None and not _matches_preset(stored, PRESETS[args.preset]):
        raise CliError(f"--preset {args.preset} conflicts with the stored config of {run_dir.path}: --resume "
                       f"continues the stored config, so drop the flag, or train a new run into another --out")
    return stored.with_overrides(epochs=args.epochs or stored.loop.epochs, device=args.device)


def _matches_preset(stored: TrainConfig, preset: TrainConfig) -> bool:
    """Whether ``stored`` is ``preset`` with some of the flags of this command applied."""
    from dataclasses import replace

    candidate = preset.with_overrides(
        **{flag.field: getattr(stored.loop, flag.field) for flag in LOOP_FLAGS},
        architecture=str(getattr(stored.ddpg.architecture, "value", stored.ddpg.architecture)))
    candidate = replace(candidate, ddpg=replace(candidate.ddpg, bf16=stored.ddpg.bf16),
                        reward_model=replace(candidate.reward_model, bf16=stored.reward_model.bf16))
    return candidate.to_dict() == stored.to_dict()


def _given(args: argparse.Namespace, name: str) -> Any:
    """A flag's value, or its default where it was not given."""
    value = getattr(args, name)
    return DEFAULTS[name] if value is None else value
