"""Whether bfloat16 pays on a device: measured on CPUs, where a missing bf16 kernel costs a factor 60.

On a CPU without a native bf16 matmul (AVX2-only machines such as AMD EPYC before Zen 4, or any CPU whose oneDNN
instruction set is capped, e.g. ``ONEDNN_MAX_CPU_ISA=AVX2``) torch falls back to a reference kernel: a 256³ matmul
runs at ~1.5 GFLOP/s in bf16 against ~40-100 in fp32 (one thread). CPU flags do not tell (the cap hides AMX that
``lscpu`` shows), so the rates are measured on a small matmul (< 0.2 s) and compared. On CUDA, torch's own check is
used.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import torch

#: bf16 counts as native when its matmul runs at least this fraction of fp32's rate (native: 1-6×; fallback: 1/60).
NATIVE_FRACTION = 0.5
_SIZE = 256
_REPEATS = 7


@dataclass(frozen=True)
class Bf16Support:
    """What the bf16 check found on one device."""

    device: str
    native: bool
    fp32_gflops: float | None = None
    """Measured fp32 matmul rate (CPU only)."""
    bf16_gflops: float | None = None
    """Measured bf16 matmul rate (CPU only)."""

    def refusal(self) -> str:
        """One line saying why ``--bf16`` is refused here and what to use instead."""
        if self.fp32_gflops is None or self.bf16_gflops is None:
            return f"--bf16: {self.device} has no bf16 support in this torch build: drop --bf16 (fp32 works everywhere)"
        slower = self.fp32_gflops / max(self.bf16_gflops, 1e-9)
        return (f"--bf16: this CPU has no native bf16 matmul (bf16 {self.bf16_gflops:.1f} GFLOP/s against "
                f"{self.fp32_gflops:.0f} GFLOP/s in fp32, {slower:.0f}x slower): drop --bf16, fp32 is the fast "
                "choice here (bf16 pays on GPUs and on CPUs with AMX)")


def _matmul_gflops(dtype: torch.dtype) -> float:
    """Best-of-N rate of a 256³ matmul in ``dtype`` on one CPU thread (a kernel's speed, not the machine's load)."""
    return matmul_gflops(dtype, threads=1)


def matmul_gflops(dtype: torch.dtype = torch.float32, *, threads: int | None = None, size: int = _SIZE) -> float:
    """Best-of-N rate (GFLOP/s) of a ``size``³ CPU matmul in ``dtype`` with ``threads`` threads (default: torch's)."""
    generator = torch.Generator().manual_seed(0)
    a = torch.randn(size, size, generator=generator).to(dtype)
    b = torch.randn(size, size, generator=generator).to(dtype)
    previous = torch.get_num_threads()
    torch.set_num_threads(threads or previous)
    try:
        a @ b  # first call: kernel selection and allocation
        best = float("inf")
        for _ in range(_REPEATS):
            start = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - start)
    finally:
        torch.set_num_threads(previous)
    return 2 * size**3 / max(best, 1e-9) / 1e9


def bf16_support(device: str = "cpu") -> Bf16Support:
    """Whether bf16 autocast is worth using on ``device`` (``cpu``, ``cuda`` or ``cuda:N``)."""
    if device.startswith("cuda"):
        native = torch.cuda.is_available() and torch.cuda.is_bf16_supported()
        return Bf16Support(device=device, native=native)
    fp32, bf16 = _matmul_gflops(torch.float32), _matmul_gflops(torch.bfloat16)
    return Bf16Support(device=device, native=bf16 >= NATIVE_FRACTION * fp32, fp32_gflops=fp32, bf16_gflops=bf16)
