"""numpy reference of the STREAM kernels."""

from __future__ import annotations

import numpy as np


class StreamPlan:
    """Host arrays; the output starts as NaN so an unwritten element shows."""

    def __init__(self, rt, op: str, b: np.ndarray, c: np.ndarray, scalar: float):
        self.op = op
        self.b = b  # read only: no copy needed
        self.c = c
        self.s = np.float32(scalar)
        self.a = np.full_like(b, np.nan)

    def run(self) -> None:
        if self.op == "triad":
            # Two passes (numpy has no fused multiply-add ufunc): 20 B/element move, STREAM counts 12.
            np.multiply(self.c, self.s, out=self.a)
            np.add(self.a, self.b, out=self.a)
        else:
            np.copyto(self.a, self.b)

    def fetch(self) -> np.ndarray:
        return self.a.copy()
