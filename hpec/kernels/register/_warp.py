"""Warp normal equations: a thread per chunk of points sums its points' terms in a fixed order
and writes one row; the host sums the rows."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels.register import CHUNK, NTERMS

wp = import_warp()

_vec30d = wp.types.vector(length=NTERMS, dtype=wp.float64)


@wp.kernel
def _accumulate(p: wp.array2d(dtype=wp.float64), T: wp.mat44d, packed: wp.array2d(dtype=wp.float64),
                sx: int, sy: int, sz: int, o: wp.vec3d, res: wp.float64, delta: wp.float64,
                cutoff: wp.float64, out: wp.array2d(dtype=wp.float64), chunk: int):
    c = wp.tid()
    one = wp.float64(1.0)
    zero = wp.float64(0.0)
    half = wp.float64(0.5)
    h0 = wp.float64(sx) - wp.float64(1.000001)
    h1 = wp.float64(sy) - wp.float64(1.000001)
    h2 = wp.float64(sz) - wp.float64(1.000001)
    acc = _vec30d()
    for j in range(chunk):
        n = c * chunk + j
        if n < p.shape[0]:
            x0 = T[0, 0] * p[n, 0] + T[0, 1] * p[n, 1] + T[0, 2] * p[n, 2] + T[0, 3]
            x1 = T[1, 0] * p[n, 0] + T[1, 1] * p[n, 1] + T[1, 2] * p[n, 2] + T[1, 3]
            x2 = T[2, 0] * p[n, 0] + T[2, 1] * p[n, 1] + T[2, 2] * p[n, 2] + T[2, 3]
            u0 = (x0 - o[0]) / res
            u1 = (x1 - o[1]) / res
            u2 = (x2 - o[2]) / res
            inside = int(1)
            if u0 < zero or u0 > h0 or u1 < zero or u1 > h1 or u2 < zero or u2 > h2:
                inside = 0
            u0 = wp.min(wp.max(u0, zero), h0)
            u1 = wp.min(wp.max(u1, zero), h1)
            u2 = wp.min(wp.max(u2, zero), h2)
            i0 = int(wp.floor(u0))
            i1 = int(wp.floor(u1))
            i2 = int(wp.floor(u2))
            f0 = u0 - wp.float64(i0)
            f1 = u1 - wp.float64(i1)
            f2 = u2 - wp.float64(i2)
            d = zero
            g0 = zero
            g1 = zero
            g2 = zero
            for dx in range(2):
                wx = one - f0
                if dx == 1:
                    wx = f0
                for dy in range(2):
                    wy = one - f1
                    if dy == 1:
                        wy = f1
                    for dz in range(2):
                        wz = one - f2
                        if dz == 1:
                            wz = f2
                        wgt = wx * wy * wz
                        row = ((i0 + dx) * sy + (i1 + dy)) * sz + (i2 + dz)
                        d += wgt * packed[row, 0]
                        g0 += wgt * packed[row, 1]
                        g1 += wgt * packed[row, 2]
                        g2 += wgt * packed[row, 3]
            w = zero
            if inside == 1 and d <= cutoff:
                w = one
                if d > delta:
                    w = delta / wp.max(d, wp.float64(1e-12))
            if w > zero:
                rho = half * d * d
                if d > delta:
                    rho = delta * (d - half * delta)
                acc[27] += rho
                J = wp.vector(x1 * g2 - x2 * g1, x2 * g0 - x0 * g2, x0 * g1 - x1 * g0, g0, g1, g2, length=6,
                              dtype=wp.float64)
                k = int(0)
                for a in range(6):
                    acc[21 + a] += w * J[a] * d
                    for b in range(a, 6):
                        acc[k] += w * J[a] * J[b]
                        k += 1
            else:
                acc[27] += half * delta * cutoff
            if inside == 1 and d <= delta:
                acc[28] += one
                acc[29] += d * d
    for k in range(NTERMS):
        out[c, k] = acc[k]


PARTS = wp.constant(128)  # first-level partial sums of the device reduction


@wp.kernel
def _sum_rows(rows: wp.array2d(dtype=wp.float64), part: wp.array2d(dtype=wp.float64)):
    # part[s, k] = rows[s, k] + rows[s + PARTS, k] + ... (a fixed order: a run repeats bit for bit)
    k, s = wp.tid()
    acc = wp.float64(0.0)
    for r in range(s, rows.shape[0], PARTS):
        acc += rows[r, k]
    part[s, k] = acc


@wp.kernel
def _sum_parts(part: wp.array2d(dtype=wp.float64), total: wp.array(dtype=wp.float64)):
    k = wp.tid()
    acc = wp.float64(0.0)
    for s in range(part.shape[0]):
        acc += part[s, k]
    total[k] = acc


def upload_field(rt, packed):
    return wp.array(packed, dtype=wp.float64, device=rt.device)


class RegisterPlan:
    """``chunk``: points a thread (default: ``CHUNK`` on the CPU, 4 on CUDA, where 2,000-3,000
    threads of 16 points each left the GPU idle); ``device_sum``: the rows summed on the device
    in two fixed-order passes and 30 numbers read back (default on CUDA) instead of every row
    read back and summed by numpy."""

    def __init__(self, rt, p, packed, shape, origin, res, delta, cutoff, chunk=None, device_sum=None):
        dev = self.dev = rt.device
        self.chunk = int(chunk) if chunk is not None else (4 if rt.is_cuda else CHUNK)
        if self.chunk < 1:
            raise ValueError(f"chunk must be a positive number of points, got {chunk}")
        self.device_sum = rt.is_cuda if device_sum is None else bool(device_sum)
        if isinstance(p, wp.array):  # already on the device (a points plan's valid_points)
            if p.dtype != wp.float64 or p.ndim != 2 or p.shape[1] != 3:
                raise ValueError(f"device points must be a float64 (N, 3) Warp array, got {p.dtype} {p.shape}")
            if wp.get_device(p.device) != wp.get_device(dev):
                raise ValueError(f"points are on {p.device}, the plan on {dev}")
            self.p = p
        else:
            self.p = wp.array(p, dtype=wp.float64, device=dev)
        self.packed = packed
        self.nchunks = -(-p.shape[0] // self.chunk)
        self.out = wp.zeros((self.nchunks, NTERMS), dtype=wp.float64, device=dev)
        if self.device_sum:
            self.part = wp.zeros((PARTS, NTERMS), dtype=wp.float64, device=dev)
            self.total = wp.zeros(NTERMS, dtype=wp.float64, device=dev)
        self.args = (shape[0], shape[1], shape[2], wp.vec3d(*origin), wp.float64(res), wp.float64(delta),
                     wp.float64(cutoff))

    def normal_equations(self, T):
        Tm = wp.mat44d(*np.asarray(T, np.float64).ravel())
        wp.launch(_accumulate, dim=self.nchunks, inputs=[self.p, Tm, self.packed, *self.args, self.out, self.chunk],
                  device=self.dev)
        if not self.device_sum:
            return self.out.numpy().sum(axis=0)
        wp.launch(_sum_rows, dim=(NTERMS, PARTS), inputs=[self.out, self.part], device=self.dev)
        wp.launch(_sum_parts, dim=NTERMS, inputs=[self.part, self.total], device=self.dev)
        return self.total.numpy()
