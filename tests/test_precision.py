"""The bf16 check: refused where bf16 matmuls fall back to a slow kernel, allowed where they are native."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from imagine_phys import precision

#: Kernels capped at AVX2: no bf16 instructions, whatever the CPU has (what an AVX2-only AMD EPYC runs).
AVX2_KERNELS = {"ATEN_CPU_CAPABILITY": "avx2", "MKL_ENABLE_INSTRUCTIONS": "AVX2", "ONEDNN_MAX_CPU_ISA": "AVX2"}


def _check_in_subprocess(env: dict[str, str]) -> dict:
    code = ("import json, dataclasses; from imagine_phys.precision import bf16_support; "
            "print(json.dumps(dataclasses.asdict(bf16_support('cpu'))))")
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.splitlines()[-1])


def test_measured_fallback_kernel_is_not_native() -> None:
    found = _check_in_subprocess(AVX2_KERNELS)
    assert not found["native"], found
    assert found["bf16_gflops"] < precision.NATIVE_FRACTION * found["fp32_gflops"]


@pytest.mark.parametrize(("fp32", "bf16", "native"), [(100.0, 1.5, False), (100.0, 45.0, False),
                                                       (100.0, 60.0, True), (300.0, 700.0, True)])
def test_native_when_bf16_keeps_half_of_the_fp32_rate(monkeypatch, fp32, bf16, native) -> None:
    rates = {precision.torch.float32: fp32, precision.torch.bfloat16: bf16}
    monkeypatch.setattr(precision, "_matmul_gflops", rates.__getitem__)
    found = precision.bf16_support("cpu")
    assert found.native is native
    assert (found.fp32_gflops, found.bf16_gflops) == (fp32, bf16)


def test_refusal_is_one_line_with_the_rates_and_what_to_do_instead() -> None:
    line = precision.Bf16Support("cpu", native=False, fp32_gflops=105.0, bf16_gflops=1.7).refusal()
    assert "\n" not in line
    assert "1.7 GFLOP/s" in line and "105 GFLOP/s" in line and "62x slower" in line
    assert "drop --bf16" in line and "fp32" in line


def test_cuda_without_a_gpu_is_not_native() -> None:
    if precision.torch.cuda.is_available():
        pytest.skip("a GPU is visible")
    found = precision.bf16_support("cuda")
    assert not found.native and "drop --bf16" in found.refusal()
