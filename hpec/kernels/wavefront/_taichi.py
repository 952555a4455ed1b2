"""Taichi wavefront: parallel Bellman-Ford relaxation until no cell changes."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi

ti = import_taichi()

_f64_3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
_i32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)


@ti.kernel
def _relax(c: _f64_3, src: _f64_3, dst: _f64_3, changed: _i32_1):
    nx, ny, nz = c.shape[0], c.shape[1], c.shape[2]
    for x, y, z in ti.ndrange(nx, ny, nz):
        best = src[x, y, z]
        cv = c[x, y, z]
        if cv < ti.f64(1e300):
            for i, j, k in ti.static(ti.ndrange((-1, 2), (-1, 2), (-1, 2))):
                if ti.static(i != 0 or j != 0 or k != 0):
                    xx, yy, zz = x + i, y + j, z + k
                    if 0 <= xx < nx and 0 <= yy < ny and 0 <= zz < nz:
                        cu = c[xx, yy, zz]
                        du = src[xx, yy, zz]
                        if cu < ti.f64(1e300) and du < ti.f64(1e300):
                            ln = ti.sqrt(ti.cast(i * i + j * j + k * k, ti.f64))
                            cand = du + ln * ((cu + cv) / ti.cast(2.0, ti.f64))
                            if cand < best:
                                best = cand
        dst[x, y, z] = best
        if best < src[x, y, z]:
            changed[0] = 1


def cost_to_go(rt, c: np.ndarray, goal) -> np.ndarray:
    cc = np.where(np.isfinite(c), c, 1e301)
    d0 = np.full(c.shape, 1e301)
    d0[goal] = 0.0
    C = ti.ndarray(ti.f64, shape=c.shape)
    C.from_numpy(cc)
    a = ti.ndarray(ti.f64, shape=c.shape)
    a.from_numpy(d0)
    b = ti.ndarray(ti.f64, shape=c.shape)
    flag = ti.ndarray(ti.i32, shape=1)
    zero = np.zeros(1, np.int32)
    while True:
        flag.from_numpy(zero)
        _relax(C, a, b, flag)
        a, b = b, a
        if flag.to_numpy()[0] == 0:
            break
    d = a.to_numpy()
    return np.where(d > 1e300, np.inf, d)
