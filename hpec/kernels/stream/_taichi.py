"""Taichi STREAM kernels (CPU: all hardware threads; CUDA)."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.


import numpy as np

from hpec.backends import import_taichi

ti = import_taichi()

_vec = ti.types.ndarray(dtype=ti.f32, ndim=1)


@ti.kernel
def _triad(a: _vec, b: _vec, c: _vec, s: ti.f32):
    for i in range(a.shape[0]):
        a[i] = b[i] + s * c[i]


@ti.kernel
def _copy(a: _vec, b: _vec):
    for i in range(a.shape[0]):
        a[i] = b[i]


class StreamPlan:
    def __init__(self, rt, op: str, b: np.ndarray, c: np.ndarray, scalar: float):
        n = b.shape[0]
        self.op = op
        self.s = float(scalar)
        self.a = ti.ndarray(ti.f32, shape=n)
        self.a.from_numpy(np.full(n, np.nan, dtype=np.float32))
        self.b = ti.ndarray(ti.f32, shape=n)
        self.b.from_numpy(b)
        self.c = ti.ndarray(ti.f32, shape=n)
        self.c.from_numpy(c)

    def run(self) -> None:
        if self.op == "triad":
            _triad(self.a, self.b, self.c, self.s)
        else:
            _copy(self.a, self.b)

    def fetch(self) -> np.ndarray:
        return self.a.to_numpy()
