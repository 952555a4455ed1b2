"""Warp STREAM kernels (CPU: one thread; CUDA)."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.


import numpy as np

from hpec.backends import import_warp

wp = import_warp()


@wp.kernel
def _triad(a: wp.array(dtype=wp.float32), b: wp.array(dtype=wp.float32), c: wp.array(dtype=wp.float32), s: wp.float32):
    i = wp.tid()
    a[i] = b[i] + s * c[i]


@wp.kernel
def _copy(a: wp.array(dtype=wp.float32), b: wp.array(dtype=wp.float32)):
    i = wp.tid()
    a[i] = b[i]


class StreamPlan:
    def __init__(self, rt, op: str, b: np.ndarray, c: np.ndarray, scalar: float):
        n = b.shape[0]
        dev = rt.device
        self.a = wp.array(np.full(n, np.nan, dtype=np.float32), dtype=wp.float32, device=dev)
        self.b = wp.array(b, dtype=wp.float32, device=dev)
        self.c = wp.array(c, dtype=wp.float32, device=dev)
        if op == "triad":
            args, kernel = [self.a, self.b, self.c, float(scalar)], _triad
        else:
            args, kernel = [self.a, self.b], _copy
        # A recorded launch keeps argument packing out of the timed run().
        self._launch = wp.launch(kernel, dim=n, inputs=args, device=dev, record_cmd=True)

    def run(self) -> None:
        self._launch.launch()

    def fetch(self) -> np.ndarray:
        return self.a.numpy()
