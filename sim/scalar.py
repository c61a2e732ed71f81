"""Scalar helpers the compiled kernels of every rig and law share."""

from __future__ import annotations

from ._jit import kernel


@kernel
def sign(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0
