"""``relu(x Wᵀ + b)`` with oneDNN's fused bf16 kernel on CPU when it is there, the plain ops otherwise.

Under bfloat16 autocast on CPU the separate ReLU pass over the (B·K, G·100) activations costs about as much as the
matmul itself (bf16 element-wise ops are slow here); ``torch.ops.mkldnn._linear_pointwise`` applies it inside the
matmul. It is a private op, so it is probed once on a tiny input (available, runs, agrees with the plain ops) and
the plain path is used whenever the probe fails. Nothing depends on AMX: the op runs without it, only slower.
"""

from __future__ import annotations

import logging
from functools import cache

import torch
from torch import nn

logger = logging.getLogger(__name__)


@cache
def fused_bf16_available() -> bool:
    """Whether the oneDNN fused linear+ReLU op exists, runs on bf16 CPU tensors and matches the plain ops."""
    try:
        op = torch.ops.mkldnn._linear_pointwise
        generator = torch.Generator().manual_seed(0)
        x = torch.randn(8, 5, generator=generator).bfloat16()
        w = torch.randn(6, 5, generator=generator).bfloat16()
        b = torch.randn(6, generator=generator).bfloat16()
        with torch.autocast("cpu", enabled=False):  # the probe may first run inside a caller's autocast
            fused = op(x, w, b, "relu", [], "").float()
            plain = torch.relu(nn.functional.linear(x.float(), w.float(), b.float()))
        ok = bool(torch.allclose(fused, plain, atol=0.1, rtol=0.02))
    except (AttributeError, RuntimeError, NotImplementedError) as error:
        logger.debug("fused bf16 linear+relu unavailable (%s); using the plain ops", error)
        return False
    return ok


def linear_relu(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """``relu(x @ weight.T + bias)``; bf16 and fused on CPU under bf16 autocast when possible."""
    if (
        x.device.type == "cpu"
        and torch.is_autocast_enabled("cpu")
        and torch.get_autocast_dtype("cpu") == torch.bfloat16
        and not torch.is_grad_enabled()
        and fused_bf16_available()
    ):
        dtype = torch.bfloat16
        return torch.ops.mkldnn._linear_pointwise(x.to(dtype), weight.to(dtype), bias.to(dtype), "relu", [], "")
    return nn.functional.linear(x, weight, bias).relu_()
