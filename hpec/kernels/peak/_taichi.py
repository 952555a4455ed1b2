"""Taichi FMA-chain kernel: eight independent chains per element, the loop count a runtime value.

``layout="vec"`` (CPU): the elements as 4-lane vectors read and written whole, which LLVM's SLP
vectoriser turns into SSE code (4 elements a mulps/addps: the SIMD ceiling a vectorised kernel
is set against; see studies/NOTES-stereo.md, "CPU: SIMD from Taichi after all"); the scalar
kernel is the one-lane-a-thread ceiling. The same recurrence; the results differ from the
scalar kernel's in the last bit (the chains summed in another order), both within the reference's
tolerance."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels.peak._numpy import ADD, MULT, SEED_STEP
from hpec.kernels.peak.cost import CHAINS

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


LANES = 4  # an SSE register of float32
_vec4 = ti.types.ndarray(dtype=ti.types.vector(LANES, ti.f32), ndim=1)
_state4 = ti.types.ndarray(dtype=ti.types.vector(LANES, ti.f32), ndim=2)


@ti.kernel
def _chains_vec(x: _vec4, out: _vec4, st: _state4, iterations: ti.i32, m: ti.f32, c: ti.f32, step: ti.f32,
                keep_old: ti.i32):
    # the chains' state through a scratch row of 4-lane vectors, each read before it is written:
    # LLVM packs the lanes of stores built from loaded vectors, not of loop-carried registers
    for i in range(x.shape[0]):
        v = x[i]
        for k in ti.static(range(CHAINS)):
            old = st[i, k]
            st[i, k] = ti.select(keep_old != 0, old, v + k * step)
        for _ in range(iterations):
            for k in ti.static(range(CHAINS)):
                a = st[i, k]
                st[i, k] = ti.select(keep_old != 0, a, a * m + c)
        s = st[i, 0]
        for k in ti.static(range(1, CHAINS)):
            s += st[i, k]
        out[i] = s


class PeakPlan:
    def __init__(self, rt, x: np.ndarray, iterations: int, layout: str = "scalar"):
        if layout not in ("scalar", "vec"):
            raise ValueError(f"layout must be 'scalar' or 'vec', got {layout!r}")
        n = x.shape[0]
        if layout == "vec" and (rt.is_cuda or n % LANES):
            raise ValueError(f"the vec layout is for the CPU and a multiple of {LANES} elements, got n={n} on {rt.device}")
        self.iterations, self.layout, self.n = iterations, layout, n
        if layout == "vec":
            self.x = ti.ndarray(ti.types.vector(LANES, ti.f32), shape=n // LANES)
            self.x.from_numpy(x.reshape(-1, LANES))
            self.out = ti.ndarray(ti.types.vector(LANES, ti.f32), shape=n // LANES)
            self.out.from_numpy(np.full((n // LANES, LANES), np.nan, dtype=np.float32))
            self.st = ti.ndarray(ti.types.vector(LANES, ti.f32), shape=(n // LANES, CHAINS))
        else:
            self.x = ti.ndarray(ti.f32, shape=n)
            self.x.from_numpy(x)
            self.out = ti.ndarray(ti.f32, shape=n)
            self.out.from_numpy(np.full(n, np.nan, dtype=np.float32))

    def run(self) -> None:
        if self.layout == "vec":
            _chains_vec(self.x, self.out, self.st, self.iterations, MULT, ADD, SEED_STEP, 0)
        else:
            _chains(self.x, self.out, self.iterations, MULT, ADD, SEED_STEP)

    def fetch(self) -> np.ndarray:
        return self.out.to_numpy().reshape(self.n)
