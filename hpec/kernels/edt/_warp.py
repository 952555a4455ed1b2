"""Warp EDT: Felzenszwalb-Huttenlocher along each axis, a thread per line."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels.edt import INF

wp = import_warp()


@wp.func
def _at(src: wp.array3d(dtype=wp.int64), axis: int, q: int, i0: int, i1: int):
    if axis == 0:
        return src[q, i0, i1]
    if axis == 1:
        return src[i0, q, i1]
    return src[i0, i1, q]


@wp.func
def _put(dst: wp.array3d(dtype=wp.int64), axis: int, q: int, i0: int, i1: int, value: wp.int64):
    if axis == 0:
        dst[q, i0, i1] = value
    elif axis == 1:
        dst[i0, q, i1] = value
    else:
        dst[i0, i1, q] = value


@wp.kernel
def _pass(src: wp.array3d(dtype=wp.int64), dst: wp.array3d(dtype=wp.int64), axis: int, n: int, b: int,
          v: wp.array2d(dtype=wp.int32), z: wp.array2d(dtype=wp.float64), inf: wp.int64):
    line = wp.tid()
    i0 = line // b
    i1 = line % b
    k = int(0)
    found = int(0)
    for q in range(n):
        fq = _at(src, axis, q, i0, i1)
        if fq < inf:
            if found == 0:
                v[line, 0] = q
                z[line, 0] = wp.float64(-1e30)
                z[line, 1] = wp.float64(1e30)
                found = 1
                k = int(0)
            else:
                s = wp.float64(0.0)
                searching = int(1)
                while searching == 1:
                    r = int(v[line, k])
                    fr = _at(src, axis, r, i0, i1)
                    s = (wp.float64(fq + wp.int64(q * q)) - wp.float64(fr + wp.int64(r * r))) / wp.float64(2 * (q - r))
                    if s <= z[line, k] and k > 0:
                        k = k - 1
                    else:
                        searching = 0
                if s <= z[line, k]:
                    v[line, 0] = q
                    z[line, 0] = wp.float64(-1e30)
                    z[line, 1] = wp.float64(1e30)
                else:
                    k = k + 1
                    v[line, k] = q
                    z[line, k] = s
                    z[line, k + 1] = wp.float64(1e30)
    k = int(0)
    for q in range(n):
        if found == 0:
            _put(dst, axis, q, i0, i1, inf)
        else:
            while z[line, k + 1] < wp.float64(q):
                k = k + 1
            r = int(v[line, k])
            _put(dst, axis, q, i0, i1, wp.int64((q - r) * (q - r)) + _at(src, axis, r, i0, i1))


@wp.func
def _dist(sq: wp.array3d(dtype=wp.int64), i: int, j: int, k: int, res: wp.float64):
    return wp.sqrt(wp.float64(sq[i, j, k])) * res


@wp.func
def _grad(sq: wp.array3d(dtype=wp.int64), i: int, j: int, k: int, axis: int, n: int, res: wp.float64):
    """numpy.gradient along ``axis`` at (i, j, k): central inside, one-sided on the faces."""
    q = i
    if axis == 1:
        q = j
    elif axis == 2:
        q = k
    lo = wp.max(q - 1, 0)
    hi = wp.min(q + 1, n - 1)
    a = _dist(sq, i, j, k, res)
    b = a
    if axis == 0:
        a = _dist(sq, hi, j, k, res)
        b = _dist(sq, lo, j, k, res)
    elif axis == 1:
        a = _dist(sq, i, hi, k, res)
        b = _dist(sq, i, lo, k, res)
    else:
        a = _dist(sq, i, j, hi, res)
        b = _dist(sq, i, j, lo, res)
    out = (a - b) / res
    if hi - lo == 2:
        out = (a - b) / (wp.float64(2.0) * res)
    return out


@wp.kernel
def _rows(sq: wp.array3d(dtype=wp.int64), res: wp.float64, rows: wp.array2d(dtype=wp.float64)):
    i, j, k = wp.tid()
    nx = sq.shape[0]
    ny = sq.shape[1]
    nz = sq.shape[2]
    r = (i * ny + j) * nz + k
    rows[r, 0] = _dist(sq, i, j, k, res)
    rows[r, 1] = _grad(sq, i, j, k, 0, nx, res)
    rows[r, 2] = _grad(sq, i, j, k, 1, ny, res)
    rows[r, 3] = _grad(sq, i, j, k, 2, nz, res)


def field_rows(rt, m: np.ndarray, res: float):
    sq = _squared_distance(rt, m)
    rows = wp.empty((m.size, 4), dtype=wp.float64, device=rt.device)
    wp.launch(_rows, dim=m.shape, inputs=[sq, wp.float64(res), rows], device=rt.device)
    return rows


def squared_distance(rt, m: np.ndarray) -> np.ndarray:
    return _squared_distance(rt, m).numpy()


@wp.kernel
def _init_f(mask: wp.array3d(dtype=wp.uint8), f: wp.array3d(dtype=wp.int64), inf: wp.int64):
    i, j, k = wp.tid()
    v = inf
    if mask[i, j, k] != wp.uint8(0):
        v = wp.int64(0)
    f[i, j, k] = v


def _sq_from_mask(rt, mask):
    """Squared distances (int64, on the device) of a 3-D uint8 ``wp.array`` mask on the device."""
    f = wp.empty(mask.shape, dtype=wp.int64, device=rt.device)
    wp.launch(_init_f, dim=mask.shape, inputs=[mask, f, wp.int64(int(INF))], device=rt.device)
    return _passes(rt, f)


def field_rows_mask(rt, mask, shape, res: float):
    """field_rows of a 3-D uint8 ``wp.array`` mask already on the device."""
    d = rt.device
    sq = _sq_from_mask(rt, mask)
    rows = wp.empty((sq.size, 4), dtype=wp.float64, device=d)
    wp.launch(_rows, dim=sq.shape, inputs=[sq, wp.float64(res), rows], device=d)
    return rows


@wp.kernel
def _within(sq: wp.array3d(dtype=wp.int64), r2: wp.int64, out: wp.array3d(dtype=wp.uint8)):
    i, j, k = wp.tid()
    out[i, j, k] = wp.where(sq[i, j, k] <= r2, wp.uint8(1), wp.uint8(0))


def within_mask(rt, mask, shape, r2: int):
    """squared distance <= r2 of a 3-D uint8 ``wp.array`` mask already on the device."""
    sq = _sq_from_mask(rt, mask)
    out = wp.empty(mask.shape, dtype=wp.uint8, device=rt.device)
    wp.launch(_within, dim=mask.shape, inputs=[sq, wp.int64(r2), out], device=rt.device)
    return out


def _squared_distance(rt, m: np.ndarray):
    return _passes(rt, wp.array(np.where(m, 0, INF).astype(np.int64), dtype=wp.int64, device=rt.device))


def _passes(rt, f):
    nx, ny, nz = f.shape
    d = rt.device
    g = wp.zeros(f.shape, dtype=wp.int64, device=d)
    lines, n = max(ny * nz, nx * nz, nx * ny), max(f.shape)
    v = wp.zeros((lines, n), dtype=wp.int32, device=d)
    z = wp.zeros((lines, n + 1), dtype=wp.float64, device=d)
    inf = wp.int64(int(INF))
    for src, dst, axis, length, count, b in ((f, g, 0, nx, ny * nz, nz), (g, f, 1, ny, nx * nz, nz),
                                             (f, g, 2, nz, nx * ny, ny)):
        wp.launch(_pass, dim=count, inputs=[src, dst, axis, length, b, v, z, inf], device=d)
    return g
