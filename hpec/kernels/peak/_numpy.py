"""numpy reference of the FMA-chain kernel (two ufunc passes per step: numpy has no FMA)."""

from __future__ import annotations

import numpy as np

from hpec.kernels.peak.cost import CHAINS

MULT = 0.9
ADD = 0.1
SEED_STEP = 0.125


def chains_reference(x: np.ndarray, iterations: int, dtype=np.float64) -> np.ndarray:
    """The exact recurrence in ``dtype``: a_j = x + j/8; a_j <- a_j * 0.9 + 0.1; out = sum_j a_j."""
    a = x.astype(dtype)[None, :] + (np.arange(CHAINS, dtype=dtype) * dtype(SEED_STEP))[:, None]
    for _ in range(iterations):
        np.multiply(a, dtype(MULT), out=a)
        np.add(a, dtype(ADD), out=a)
    return a.sum(axis=0)


class PeakPlan:
    def __init__(self, rt, x: np.ndarray, iterations: int):
        self.x = x.copy()
        self.iterations = iterations
        self.out = np.full_like(x, np.nan)

    def run(self) -> None:
        self.out[:] = chains_reference(self.x, self.iterations, np.float32)

    def fetch(self) -> np.ndarray:
        return self.out.copy()
