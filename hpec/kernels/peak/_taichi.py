"""Taichi FMA-chain kernel: eight independent chains per element, the loop count a runtime value."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels.peak._numpy import ADD, MULT, SEED_STEP

ti = import_taichi()

_vec = ti.types.ndarray(dtype=ti.f32, ndim=1)


@ti.kernel
def _chains(x: _vec, out: _vec, iterations: ti.i32, m: ti.f32, c: ti.f32, step: ti.f32):
    for i in range(x.shape[0]):
        v = x[i]
        a0 = v
        a1 = v + step
        a2 = v + 2 * step
        a3 = v + 3 * step
        a4 = v + 4 * step
        a5 = v + 5 * step
        a6 = v + 6 * step
        a7 = v + 7 * step
        for _ in range(iterations):
            a0 = a0 * m + c
            a1 = a1 * m + c
            a2 = a2 * m + c
            a3 = a3 * m + c
            a4 = a4 * m + c
            a5 = a5 * m + c
            a6 = a6 * m + c
            a7 = a7 * m + c
        out[i] = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7


class PeakPlan:
    def __init__(self, rt, x: np.ndarray, iterations: int):
        n = x.shape[0]
        self.iterations = iterations
        self.x = ti.ndarray(ti.f32, shape=n)
        self.x.from_numpy(x)
        self.out = ti.ndarray(ti.f32, shape=n)
        self.out.from_numpy(np.full(n, np.nan, dtype=np.float32))

    def run(self) -> None:
        _chains(self.x, self.out, self.iterations, MULT, ADD, SEED_STEP)

    def fetch(self) -> np.ndarray:
        return self.out.to_numpy()
