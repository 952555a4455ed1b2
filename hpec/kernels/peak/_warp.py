"""Warp FMA-chain kernel: eight independent chains per element, the loop count a runtime value."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels.peak._numpy import ADD, MULT, SEED_STEP

wp = import_warp()


@wp.kernel
def _chains(
    x: wp.array(dtype=wp.float32),
    out: wp.array(dtype=wp.float32),
    iterations: wp.int32,
    m: wp.float32,
    c: wp.float32,
    step: wp.float32,
):
    i = wp.tid()
    v = x[i]
    a0 = v
    a1 = v + step
    a2 = v + 2.0 * step
    a3 = v + 3.0 * step
    a4 = v + 4.0 * step
    a5 = v + 5.0 * step
    a6 = v + 6.0 * step
    a7 = v + 7.0 * step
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
        dev = rt.device
        self.x = wp.array(x, dtype=wp.float32, device=dev)
        self.out = wp.array(np.full(x.shape[0], np.nan, dtype=np.float32), dtype=wp.float32, device=dev)
        args = [self.x, self.out, int(iterations), MULT, ADD, SEED_STEP]
        self._launch = wp.launch(_chains, dim=x.shape[0], inputs=args, device=dev, record_cmd=True)

    def run(self) -> None:
        self._launch.launch()

    def fetch(self) -> np.ndarray:
        return self.out.numpy()
