"""Warp EDT: Felzenszwalb-Huttenlocher along each axis, a thread per line."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels._warp_launch import Relauncher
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


class _Buffers:
    """A shape's working arrays (int64 distances in and out of a pass; for the exact passes the
    lines' parabola indices and bounds, made on their first use: the truncated passes need
    none; every element written before it is read, so never cleared) and the recorded launches
    over them."""

    def __init__(self, dev, shape):
        self.dev, self.shape = dev, shape
        self.f = wp.empty(shape, dtype=wp.int64, device=dev)
        self.g = wp.empty(shape, dtype=wp.int64, device=dev)
        self._vz = None
        self.launch = Relauncher().launch

    def parabolas(self):
        """(v, z): each line's parabola indices and the bounds between them."""
        if self._vz is None:
            nx, ny, nz = self.shape
            lines, n = max(ny * nz, nx * nz, nx * ny), max(self.shape)
            self._vz = (wp.empty((lines, n), dtype=wp.int32, device=self.dev),
                        wp.empty((lines, n + 1), dtype=wp.float64, device=self.dev))
        return self._vz


_KEEP = 2  # shapes whose buffers are kept (a SLAM frame alternates the field's and the planner's)
_cache: dict = {}


def _buffers(rt, shape) -> _Buffers:
    """The buffers of ``shape`` on ``rt``'s device and current stream, kept for the next call of
    that shape (the ``_KEEP`` most recent shapes): a frame's field reuses the last frame's arrays
    and launches instead of allocating five arrays and packing seven launches anew."""
    dev = wp.get_device(rt.device)
    key = (str(dev), tuple(int(v) for v in shape), None if dev.is_cpu else dev.stream.cuda_stream)
    b = _cache.pop(key, None) or _Buffers(dev, key[1])
    _cache[key] = b  # most recent last
    while len(_cache) > _KEEP:
        _cache.pop(next(iter(_cache)))
    return b


def _device_mask(rt, m: np.ndarray):
    return wp.array(m.astype(np.uint8), dtype=wp.uint8, device=rt.device)


def field_rows(rt, m: np.ndarray, res: float, radius=None):
    if radius is not None:  # the mask up, then as a device mask
        return field_rows_mask(rt, _device_mask(rt, m), m.shape, res, radius)
    b, sq = _squared_distance(rt, m)
    rows = wp.empty((m.size, 4), dtype=wp.float64, device=rt.device)
    b.launch(_rows, m.shape, [sq, wp.float64(res), rows], rt.device)
    return rows


def squared_distance(rt, m: np.ndarray, radius=None) -> np.ndarray:
    if radius is not None:
        return _truncated(rt, _device_mask(rt, m), radius)[1].numpy()
    return _squared_distance(rt, m)[1].numpy()


@wp.kernel
def _init_f(mask: wp.array3d(dtype=wp.uint8), f: wp.array3d(dtype=wp.int64), inf: wp.int64):
    i, j, k = wp.tid()
    v = inf
    if mask[i, j, k] != wp.uint8(0):
        v = wp.int64(0)
    f[i, j, k] = v


def _sq_from_mask(rt, mask):
    """(buffers, squared distances: the buffers' int64 array on the device, valid until the
    next call of this shape) of a 3-D uint8 ``wp.array`` mask on the device."""
    b = _buffers(rt, mask.shape)
    b.launch(_init_f, mask.shape, [mask, b.f, _INF], rt.device)
    return b, _passes(rt, b)


def field_rows_mask(rt, mask, shape, res: float, radius=None, out=None):
    """field_rows of a 3-D uint8 ``wp.array`` mask already on the device, into ``out``
    (:func:`new_rows`) or a new buffer."""
    d = rt.device
    b, sq = _sq_from_mask(rt, mask) if radius is None else _truncated(rt, mask, radius)
    rows = new_rows(rt, sq.size) if out is None else out
    b.launch(_rows, sq.shape, [sq, wp.float64(res), rows], d)
    return rows


def new_rows(rt, n: int):
    return wp.empty((n, 4), dtype=wp.float64, device=rt.device)


def rows_fit(rt, rows, n: int) -> bool:
    return (isinstance(rows, wp.array) and rows.dtype == wp.float64 and rows.ndim == 2 and rows.shape[0] >= n
            and rows.shape[1] == 4 and str(rows.device) == str(rt.device))


@wp.kernel
def _within(sq: wp.array3d(dtype=wp.int64), r2: wp.int64, out: wp.array3d(dtype=wp.uint8)):
    i, j, k = wp.tid()
    out[i, j, k] = wp.where(sq[i, j, k] <= r2, wp.uint8(1), wp.uint8(0))


def within_mask(rt, mask, shape, r2: int):
    """squared distance <= r2 of a 3-D uint8 ``wp.array`` mask already on the device."""
    b, sq = _sq_from_mask(rt, mask)
    out = wp.empty(mask.shape, dtype=wp.uint8, device=rt.device)
    b.launch(_within, mask.shape, [sq, wp.int64(r2), out], rt.device)
    return out


def _squared_distance(rt, m: np.ndarray):
    b = _buffers(rt, m.shape)
    b.f.assign(np.where(m, 0, INF).astype(np.int64))
    return b, _passes(rt, b)


_INF = wp.int64(int(INF))


def _passes(rt, b: _Buffers):
    """The three passes, x then y then z, from ``b.f`` (destroyed) into ``b.g``, returned."""
    f, g = b.f, b.g
    v, z = b.parabolas()
    nx, ny, nz = f.shape
    for i, (src, dst, axis, length, count, stride) in enumerate(
            ((f, g, 0, nx, ny * nz, nz), (g, f, 1, ny, nx * nz, nz), (f, g, 2, nz, nx * ny, ny))):
        b.launch(_pass, count, [src, dst, axis, length, stride, v, z, _INF], rt.device, slot=i)
    return g


@wp.kernel
def _capped_pass(src: wp.array3d(dtype=wp.int64), mask: wp.array3d(dtype=wp.uint8), dst: wp.array3d(dtype=wp.int64),
                 axis: int, first: int, radius: int, cap: wp.int64):
    # the truncated transform's pass along ``axis``, a thread a voxel: the least of src (the mask's
    # 0 / cap on the first pass) plus the squared offset over the 2 radius + 1 voxels around it, capped
    i, j, k = wp.tid()
    q = i
    n = src.shape[0]
    if axis == 1:
        q = j
        n = src.shape[1]
    elif axis == 2:
        q = k
        n = src.shape[2]
    best = cap
    for t in range(-radius, radius + 1):
        p = q + t
        if p >= 0 and p < n:
            a = i
            b = j
            c = k
            if axis == 0:
                a = p
            elif axis == 1:
                b = p
            else:
                c = p
            v = cap
            if first != 0:
                if mask[a, b, c] != wp.uint8(0):
                    v = wp.int64(0)
            else:
                v = src[a, b, c]
            best = wp.min(best, v + wp.int64(t * t))
    dst[i, j, k] = best


def _truncated(rt, mask, radius: int):
    """(buffers, squared distances capped at (radius + 1)^2, in the buffers' ``f``) of a 3-D
    uint8 ``wp.array`` mask on the device (see the package docstring)."""
    b = _buffers(rt, mask.shape)
    cap = wp.int64((radius + 1) ** 2)
    for i, (src, dst) in enumerate(((b.g, b.f), (b.f, b.g), (b.g, b.f))):
        b.launch(_capped_pass, mask.shape, [src, mask, dst, i, int(i == 0), int(radius), cap], rt.device,
                 slot=("capped", i))
    return b, b.f
