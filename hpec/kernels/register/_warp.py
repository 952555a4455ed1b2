"""Warp normal equations: a thread per point writes its terms, the host sums them."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp

wp = import_warp()


@wp.kernel
def _accumulate(p: wp.array2d(dtype=wp.float64), T: wp.array(dtype=wp.float64), packed: wp.array2d(dtype=wp.float64),
                sx: int, sy: int, sz: int, o: wp.array(dtype=wp.float64), res: wp.float64, delta: wp.float64,
                cutoff: wp.float64, out: wp.array2d(dtype=wp.float64)):
    n = wp.tid()
    one = wp.float64(1.0)
    zero = wp.float64(0.0)
    x0 = T[0] * p[n, 0] + T[1] * p[n, 1] + T[2] * p[n, 2] + T[3]
    x1 = T[4] * p[n, 0] + T[5] * p[n, 1] + T[6] * p[n, 2] + T[7]
    x2 = T[8] * p[n, 0] + T[9] * p[n, 1] + T[10] * p[n, 2] + T[11]
    u0 = (x0 - o[0]) / res
    u1 = (x1 - o[1]) / res
    u2 = (x2 - o[2]) / res
    h0 = wp.float64(sx) - wp.float64(1.000001)
    h1 = wp.float64(sy) - wp.float64(1.000001)
    h2 = wp.float64(sz) - wp.float64(1.000001)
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
        for dy in range(2):
            for dz in range(2):
                wx = one - f0
                if dx == 1:
                    wx = f0
                wy = one - f1
                if dy == 1:
                    wy = f1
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
    rho = wp.float64(0.5) * d * d
    if d > delta:
        rho = delta * (d - wp.float64(0.5) * delta)
    for k in range(45):  # one row of terms a point, summed on the host
        out[n, k] = zero
    if w > zero:
        out[n, 42] = rho
        J = wp.vector(x1 * g2 - x2 * g1, x2 * g0 - x0 * g2, x0 * g1 - x1 * g0, g0, g1, g2, length=6,
                      dtype=wp.float64)
        for a in range(6):
            out[n, 36 + a] = w * J[a] * d
            for b in range(6):
                out[n, 6 * a + b] = w * J[a] * J[b]
    else:
        out[n, 42] = wp.float64(0.5) * delta * cutoff
    if inside == 1 and d <= delta:
        out[n, 43] = one
        out[n, 44] = d * d


def upload_field(rt, packed):
    return wp.array(packed, dtype=wp.float64, device=rt.device)


class RegisterPlan:
    def __init__(self, rt, p, packed, shape, origin, res, delta, cutoff):
        dev = self.dev = rt.device
        self.n = p.shape[0]
        self.p = wp.array(p, dtype=wp.float64, device=dev)
        self.packed = packed
        self.o = wp.array(origin, dtype=wp.float64, device=dev)
        self.T = wp.zeros(12, dtype=wp.float64, device=dev)
        self.out = wp.zeros((p.shape[0], 45), dtype=wp.float64, device=dev)
        self.args = (shape[0], shape[1], shape[2], self.o, wp.float64(res), wp.float64(delta), wp.float64(cutoff))

    def normal_equations(self, T):
        wp.copy(self.T, wp.array(np.ascontiguousarray(T[:3, :4], np.float64).ravel(), dtype=wp.float64, device=self.dev))
        wp.launch(_accumulate, dim=self.n, inputs=[self.p, self.T, self.packed, *self.args, self.out], device=self.dev)
        return self.out.numpy().sum(axis=0)
