"""Taichi EDT: Felzenszwalb-Huttenlocher along each axis, a thread per line."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels.edt import INF

ti = import_taichi()

_i64_3 = ti.types.ndarray(dtype=ti.i64, ndim=3)
_i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
_f64_2 = ti.types.ndarray(dtype=ti.f64, ndim=2)


@ti.kernel
def _pass(src: _i64_3, dst: _i64_3, axis: ti.i32, v: _i32_2, z: _f64_2, inf: ti.i64):
    """1-D squared EDT of every line of ``src`` along ``axis`` into ``dst`` (src holds f)."""
    nx, ny, nz = src.shape[0], src.shape[1], src.shape[2]
    n = nx
    if axis == 1:
        n = ny
    elif axis == 2:
        n = nz
    a = ny * nz
    b = nz
    if axis == 1:
        a, b = nx * nz, nz
    elif axis == 2:
        a, b = nx * ny, ny
    for line in range(a):
        i0 = line // b
        i1 = line % b

        # f(q) on this line: index helpers inline
        k = 0
        found = 0
        for q in range(n):
            x, y, w = q, i0, i1
            if axis == 1:
                x, y, w = i0, q, i1
            elif axis == 2:
                x, y, w = i0, i1, q
            fq = src[x, y, w]
            if fq < inf:
                if found == 0:
                    v[line, 0] = q
                    z[line, 0] = -1e30
                    z[line, 1] = 1e30
                    found = 1
                    k = 0
                else:
                    s = ti.cast(0.0, ti.f64)
                    while True:
                        r = v[line, k]
                        xr, yr, wr = r, i0, i1
                        if axis == 1:
                            xr, yr, wr = i0, r, i1
                        elif axis == 2:
                            xr, yr, wr = i0, i1, r
                        fr = src[xr, yr, wr]
                        s = (ti.cast(fq + q * q, ti.f64) - ti.cast(fr + r * r, ti.f64)) / (2.0 * (q - r))
                        if s <= z[line, k] and k > 0:
                            k -= 1
                        else:
                            break
                    if s <= z[line, k]:  # k == 0 and the new parabola hides the first one everywhere
                        v[line, 0] = q
                        z[line, 0] = -1e30
                        z[line, 1] = 1e30
                    else:
                        k += 1
                        v[line, k] = q
                        z[line, k] = s
                        z[line, k + 1] = 1e30
        k = 0
        for q in range(n):
            x, y, w = q, i0, i1
            if axis == 1:
                x, y, w = i0, q, i1
            elif axis == 2:
                x, y, w = i0, i1, q
            if found == 0:
                dst[x, y, w] = inf
            else:
                while z[line, k + 1] < q:
                    k += 1
                r = v[line, k]
                xr, yr, wr = r, i0, i1
                if axis == 1:
                    xr, yr, wr = i0, r, i1
                elif axis == 2:
                    xr, yr, wr = i0, i1, r
                dst[x, y, w] = ti.cast((q - r) * (q - r), ti.i64) + src[xr, yr, wr]


def squared_distance(rt, m: np.ndarray) -> np.ndarray:
    nx, ny, nz = m.shape
    f = ti.ndarray(ti.i64, shape=m.shape)
    f.from_numpy(np.where(m, 0, INF).astype(np.int64))
    g = ti.ndarray(ti.i64, shape=m.shape)
    lines, n = max(ny * nz, nx * nz, nx * ny), max(m.shape)
    v = ti.ndarray(ti.i32, shape=(lines, n))
    z = ti.ndarray(ti.f64, shape=(lines, n + 1))
    inf = int(INF)
    _pass(f, g, 0, v, z, inf)
    _pass(g, f, 1, v, z, inf)
    _pass(f, g, 2, v, z, inf)
    return g.to_numpy()
