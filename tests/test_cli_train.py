"""``imagine-phys train`` / ``eval`` as users type them: resume continues the stored config, stdout is strict JSON,
mistakes are one line and exit 2, Ctrl-C keeps the checkpoint, and every command counts epochs the same way."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from test_training_loop import tiny

from imagine_phys.cli import build_parser, main
from imagine_phys.training.loop import Trainer
from imagine_phys.training.run_dir import RunDir
from imagine_phys.training.runner import TrainingInterrupted, train

ROOT = Path(__file__).resolve().parents[1]
FILES = ("config.json", "metrics.jsonl", "metrics.csv", "checkpoint.pt")


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny kinematic run of 2 epochs killed after its first (reward F1 still undefined: NaN)."""
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("trained") / "run"
    train(tiny(epochs=2, reward_update_every=48), out, show_progress=False, stop_after_epochs=1)
    return out


@pytest.fixture
def run(trained: Path, tmp_path: Path) -> Path:
    """A private copy of the trained run."""
    return Path(shutil.copytree(trained, tmp_path / "run"))


def _strict(text: str) -> dict:
    def refuse(name: str) -> None:
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def _snapshot(run: Path) -> dict[str, bytes]:
    return {name: (run / name).read_bytes() for name in FILES}


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert captured.out == "" and len(err.splitlines()) == 1 and "Traceback" not in err, captured
    return err


def test_resume_continues_the_stored_config(run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = (run / "config.json").read_bytes()
    (run / ".checkpoint.pt.k1ll3d.tmp").write_bytes(b"half a checkpoint")  # left by a kill mid-write
    with open(run / "metrics.jsonl", "a") as handle:
        handle.write('{"epoch": 2, "epis')  # an append cut short by a kill
    assert main(["train", "--resume", "--out", str(run), "--env", "kinematic", "--threads", "1"]) == 0
    out = capsys.readouterr().out
    assert len(out.splitlines()) == 1
    summary = _strict(out)
    assert set(summary) == {"run_dir", "epoch", "episodes", "sr_train", "sr_test", "reward_f1"}
    assert summary["epoch"] == 2 and summary["episodes"] == 48  # the stored 2 epochs, not the preset's 25
    assert (run / "config.json").read_bytes() == config
    assert not list(run.glob(".*.tmp"))
    assert [row["epoch"] for row in RunDir(run).read_metrics()] == [1, 2]
    assert (run / "metrics.csv").read_text().count("\n") == 3


def test_a_finished_epoch_with_undefined_reward_f1_gives_null(run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "--resume", "--epochs", "1", "--out", str(run), "--threads", "1"]) == 0
    summary = _strict(capsys.readouterr().out)
    assert summary["epoch"] == 1 and summary["reward_f1"] is None


@pytest.mark.parametrize("flag", [["--env", "physics"], ["--seed", "0", "--seed", "3"], ["--preset", "paper"],
                                  ["--preset", "quick"], ["--architecture", "fa"], ["--episodes-per-epoch", "48"],
                                  ["--imagination", "random"], ["--reward", "oracle"], ["--bf16"]])
def test_resume_refuses_a_flag_that_contradicts_the_stored_config(
    run: Path, capsys: pytest.CaptureFixture[str], flag: list[str]
) -> None:
    before = _snapshot(run)
    assert main(["train", "--resume", "--out", str(run), *flag]) == 2
    err = _one_line_error(capsys)
    assert f"{flag[0]} {flag[-1] if len(flag) > 1 else True}" in err and "stored config" in err
    assert _snapshot(run) == before


def test_a_preset_run_resumes_with_its_preset_named() -> None:
    from imagine_phys.cli.train import _matches_preset, fresh_config
    from imagine_phys.training.config import PRESETS

    argv = ["train", "--env", "physics", "--epochs", "3", "--seed", "4", "--reward", "oracle"]
    args = build_parser().parse_args(argv)
    stored = fresh_config(args)
    assert _matches_preset(stored, PRESETS["quick"]) and not _matches_preset(stored, PRESETS["paper"])


@pytest.mark.parametrize("layout", ["missing", "empty", "config-only"])
def test_resume_without_a_checkpoint_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str], layout: str) -> None:
    out = tmp_path / "run"
    if layout != "missing":
        out.mkdir()
    if layout == "config-only":
        (out / "config.json").write_text(json.dumps(tiny().to_dict()))
    assert main(["train", "--resume", "--out", str(out)]) == 2
    err = _one_line_error(capsys)
    assert "no checkpoint.pt" in err and "without --resume" in err


@pytest.mark.parametrize("damage", ["empty", "truncated", "garbage"])
@pytest.mark.parametrize("command", ["eval", "resume"])
def test_a_damaged_checkpoint_is_one_line(run: Path, capsys: pytest.CaptureFixture[str], damage: str,
                                          command: str) -> None:
    path = run / "checkpoint.pt"
    data = path.read_bytes()
    path.write_bytes({"empty": b"", "truncated": data[: len(data) // 2], "garbage": b"not a checkpoint\n" * 50}[damage])
    before = _snapshot(run)
    argv = ["eval", str(run)] if command == "eval" else ["train", "--resume", "--out", str(run)]
    assert main(argv) == 2
    err = _one_line_error(capsys)
    assert str(path) in err and "new --out" in err
    assert _snapshot(run) == before


def test_ctrl_c_keeps_the_checkpoint_and_says_how_to_resume(
    run: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = []
    real = Trainer.train_epoch

    def interrupted_second(self: Trainer, *args: object, **kwargs: object) -> dict:
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Trainer, "train_epoch", interrupted_second)
    assert main(["train", "--resume", "--epochs", "4", "--out", str(run), "--threads", "1"]) == 130
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.strip().splitlines()[-1] == f"interrupted after epoch 2: rerun with --resume --out {run}"
    assert RunDir(run).load_checkpoint()["epoch"] == 2
    assert json.loads((run / "config.json").read_text())["loop"]["epochs"] == 4  # extended by --epochs


def test_ctrl_c_in_a_callback_names_the_last_checkpointed_epoch(tmp_path: Path) -> None:
    def stop(trainer: Trainer, row: dict) -> None:
        raise KeyboardInterrupt

    with pytest.raises(TrainingInterrupted) as caught:
        train(tiny(epochs=2, eval_episodes_per_goal=0), tmp_path / "run", show_progress=False, on_epoch=stop)
    assert caught.value.epoch == 1 and RunDir(tmp_path / "run").load_checkpoint()["epoch"] == 1


@pytest.mark.parametrize("args, words", [
    (["--epochs", "-1"], "epochs must be an integer of at least 1; got -1"),
    (["--episodes-per-epoch", "0"], "positive multiple of the 12-episode cycle"),
    (["--episodes-per-epoch", "10"], "positive multiple of the 12-episode cycle (12, 24, ...); got 10"),
    (["--seed", "-2"], "seed must be"),
    (["--threads", "0"], "--threads must be at least 1"),
    (["--record", "train.txt"], ".rrd"),
])
def test_bad_values_are_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], words: str
) -> None:
    assert main(["train", *args, "--out", str(tmp_path / "run")]) == 2
    assert words in _one_line_error(capsys)
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_out_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "afile").write_text("")
    assert main(["train", "--epochs", "1", "--out", str(tmp_path / "afile" / "run")]) == 2
    err = _one_line_error(capsys)
    assert "is a file" in err and "--out" in err


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU")
@pytest.mark.parametrize("command", ["train", "eval"])
def test_device_cuda_without_a_gpu_points_at_the_readme(run: Path, capsys: pytest.CaptureFixture[str],
                                                        command: str) -> None:
    argv = ["train", "--device", "cuda", "--out", str(run.parent / "new")] if command == "train" else \
        ["eval", str(run), "--device", "cuda"]
    assert main(argv) == 2
    err = _one_line_error(capsys)
    assert "'GPU'" in err and "README.md" in err and "Set up on a fresh machine" in err
    readme = (ROOT / "README.md").read_text()
    setup = readme[readme.index("## Set up on a fresh machine"):readme.index("## What is here")]
    assert "### GPU" in setup and "--index-url https://download.pytorch.org/whl/cu128" in setup
    assert not (run.parent / "new").exists()


def test_eval_counts_epochs_as_train_does(run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", str(run), "--json", "--episodes-per-goal", "1"]) == 0
    report = _strict(capsys.readouterr().out)
    assert report["epoch"] == RunDir(run).read_metrics()[-1]["epoch"] == 1


def test_eval_without_a_checkpoint_does_not_talk_of_resuming(run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (run / "checkpoint.pt").unlink()
    assert main(["eval", str(run)]) == 2
    err = _one_line_error(capsys)
    assert "checkpoint.pt" in err and "resume" not in err


def test_stdout_is_only_the_json_and_stderr_has_a_line_per_epoch(run: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "imagine_phys.cli", "train", "--resume", "--out", str(run),
                           "--threads", "1"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert _strict(done.stdout)["epoch"] == 2 and len(done.stdout.splitlines()) == 1
    lines = [line for line in done.stderr.splitlines() if line.startswith("epoch 2/2")]
    assert len(lines) == 1
    assert all(w in lines[0] for w in ("SR train", "test", "reward F1", " s ", "ETA 0m00s")), lines


#: Float kernels capped at AVX2 (no bf16 instructions), as on an AVX2-only AMD EPYC, whatever this CPU has.
AVX2_KERNELS = {"ATEN_CPU_CAPABILITY": "avx2", "MKL_ENABLE_INSTRUCTIONS": "AVX2", "ONEDNN_MAX_CPU_ISA": "AVX2"}


def test_bf16_is_refused_where_bf16_matmuls_are_not_native(tmp_path: Path) -> None:
    import os

    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "imagine_phys.cli", "train", "--bf16", "--epochs", "1",
                           "--out", str(out)], env={**os.environ, **AVX2_KERNELS}, capture_output=True, text=True,
                          cwd=ROOT, timeout=300, check=False)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "no native bf16 matmul" in lines[0] and "drop --bf16" in lines[0], done.stderr
    assert done.stdout == "" and not out.exists()


def test_bf16_of_a_stored_run_is_checked_on_resume(run: Path, monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from imagine_phys import precision
    from imagine_phys.training.config import TrainConfig

    config = TrainConfig.from_dict(json.loads((run / "config.json").read_text()))
    stored = config.to_dict()
    stored["ddpg"]["bf16"] = True
    (run / "config.json").write_text(json.dumps(stored))
    before = _snapshot(run)
    monkeypatch.setattr(precision, "_matmul_gflops", {torch.float32: 100.0, torch.bfloat16: 1.5}.__getitem__)
    assert main(["train", "--resume", "--out", str(run)]) == 2
    assert "drop --bf16" in _one_line_error(capsys)
    assert _snapshot(run) == before


def test_eval_records_the_agent_it_evaluated(run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from imagine_phys.viz.readback import read_columns, verify

    rrd = tmp_path / "eval" / "agent.rrd"
    assert main(["eval", str(run), "--json", "--episodes-per-goal", "1", "--record", str(rrd)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0].startswith(f"recorded 3 episode(s), 150 steps, to {rrd}")
    assert _strict(out[-1])["run_dir"] == str(run)
    assert verify(rrd).returncode == 0
    goals = read_columns(rrd)["world/goal"]["Points2D:labels"].values
    assert [g[0] for g in goals] == ["Grow any plant"] * 3
