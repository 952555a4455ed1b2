"""Taichi normal equations: a thread per point writes its terms, the host sums them."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi

ti = import_taichi()

_f64_1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
_f64_2 = ti.types.ndarray(dtype=ti.f64, ndim=2)


@ti.kernel
def _accumulate(p: _f64_2, T: _f64_1, packed: _f64_2, sx: ti.i32, sy: ti.i32, sz: ti.i32, o: _f64_1, res: ti.f64,
                delta: ti.f64, cutoff: ti.f64, out: _f64_2):
    for n in range(p.shape[0]):
        x = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)
        for r in ti.static(range(3)):
            x[r] = T[4 * r + 0] * p[n, 0] + T[4 * r + 1] * p[n, 1] + T[4 * r + 2] * p[n, 2] + T[4 * r + 3]
        u = (x - ti.Vector([o[0], o[1], o[2]], dt=ti.f64)) / res
        hi = ti.Vector([sx - 1.000001, sy - 1.000001, sz - 1.000001], dt=ti.f64)
        inside = 1
        for a in ti.static(range(3)):
            if u[a] < 0.0 or u[a] > hi[a]:
                inside = 0
            u[a] = ti.min(ti.max(u[a], 0.0), hi[a])
        i0 = ti.cast(ti.floor(u[0]), ti.i64)
        i1 = ti.cast(ti.floor(u[1]), ti.i64)
        i2 = ti.cast(ti.floor(u[2]), ti.i64)
        f = u - ti.Vector([ti.cast(i0, ti.f64), ti.cast(i1, ti.f64), ti.cast(i2, ti.f64)], dt=ti.f64)
        syz = ti.cast(sy, ti.i64) * sz
        base = i0 * syz + i1 * sz + i2
        acc = ti.Vector([0.0, 0.0, 0.0, 0.0], dt=ti.f64)
        for dx, dy, dz in ti.static(ti.ndrange(2, 2, 2)):
            wgt = (f[0] if dx else 1.0 - f[0]) * (f[1] if dy else 1.0 - f[1]) * (f[2] if dz else 1.0 - f[2])
            row = base + dx * syz + dy * sz + dz
            for c in ti.static(range(4)):
                acc[c] += wgt * packed[row, c]
        d = acc[0]
        g = ti.Vector([acc[1], acc[2], acc[3]], dt=ti.f64)
        w = 0.0
        if inside == 1 and d <= cutoff:
            w = 1.0
            if d > delta:
                w = delta / ti.max(d, 1e-12)
        rho = 0.5 * d * d
        if d > delta:
            rho = delta * (d - 0.5 * delta)
        # one row of terms a point, summed on the host (no atomics: no contention, a fixed order)
        for k in range(45):
            out[n, k] = 0.0
        if w > 0.0:
            out[n, 42] = rho
            xg = x.cross(g)
            J = ti.Vector([xg[0], xg[1], xg[2], g[0], g[1], g[2]], dt=ti.f64)
            for a in ti.static(range(6)):
                out[n, 36 + a] = w * J[a] * d
                for b in ti.static(range(6)):
                    out[n, 6 * a + b] = w * J[a] * J[b]
        else:
            out[n, 42] = 0.5 * delta * cutoff
        if inside == 1 and d <= delta:
            out[n, 43] = 1.0
            out[n, 44] = d * d


def upload_field(rt, packed):
    a = ti.ndarray(ti.f64, shape=packed.shape)
    a.from_numpy(packed)
    return a


class RegisterPlan:
    def __init__(self, rt, p, packed, shape, origin, res, delta, cutoff):
        self.n = p.shape[0]
        self.p = ti.ndarray(ti.f64, shape=p.shape)
        self.p.from_numpy(p)
        self.packed = packed
        self.o = ti.ndarray(ti.f64, shape=3)
        self.o.from_numpy(origin)
        self.T = ti.ndarray(ti.f64, shape=12)
        self.out = ti.ndarray(ti.f64, shape=(p.shape[0], 45))
        self.args = (shape[0], shape[1], shape[2], self.o, res, delta, cutoff)

    def normal_equations(self, T):
        self.T.from_numpy(np.ascontiguousarray(T[:3, :4], np.float64).ravel())
        _accumulate(self.p, self.T, self.packed, *self.args[:3], self.args[3], *self.args[4:], self.out)
        return self.out.to_numpy().sum(axis=0)
