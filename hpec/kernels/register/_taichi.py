"""Taichi normal equations: a thread per chunk of points sums its points' terms in a fixed order
and writes one row; the host sums the rows."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels.register import CHUNK, NTERMS

ti = import_taichi()

_f64_2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
_mat34 = ti.types.matrix(3, 4, ti.f64)
_vec3 = ti.types.vector(3, ti.f64)


@ti.kernel
def _accumulate(p: _f64_2, T: _mat34, packed: _f64_2, sx: ti.i32, sy: ti.i32, sz: ti.i32, o: _vec3, res: ti.f64,
                delta: ti.f64, cutoff: ti.f64, out: _f64_2):
    npts = p.shape[0]
    for c in range(out.shape[0]):
        acc = ti.Vector.zero(ti.f64, NTERMS)
        for j in range(CHUNK):
            n = c * CHUNK + j
            if n < npts:
                x = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)
                for r in ti.static(range(3)):
                    x[r] = T[r, 0] * p[n, 0] + T[r, 1] * p[n, 1] + T[r, 2] * p[n, 2] + T[r, 3]
                u = (x - o) / res
                hi = ti.Vector([ti.cast(sx, ti.f64) - ti.f64(1.000001), ti.cast(sy, ti.f64) - ti.f64(1.000001),
                                ti.cast(sz, ti.f64) - ti.f64(1.000001)], dt=ti.f64)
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
                s = ti.Vector([0.0, 0.0, 0.0, 0.0], dt=ti.f64)
                for dx, dy, dz in ti.static(ti.ndrange(2, 2, 2)):
                    wgt = (f[0] if dx else 1.0 - f[0]) * (f[1] if dy else 1.0 - f[1]) * (f[2] if dz else 1.0 - f[2])
                    row = base + dx * syz + dy * sz + dz
                    for k in ti.static(range(4)):
                        s[k] += wgt * packed[row, k]
                d = s[0]
                g = ti.Vector([s[1], s[2], s[3]], dt=ti.f64)
                w = ti.f64(0.0)
                if inside == 1 and d <= cutoff:
                    w = ti.f64(1.0)
                    if d > delta:
                        w = delta / ti.max(d, ti.f64(1e-12))
                if w > 0.0:
                    rho = 0.5 * d * d
                    if d > delta:
                        rho = delta * (d - 0.5 * delta)
                    acc[27] += rho
                    xg = x.cross(g)
                    J = ti.Vector([xg[0], xg[1], xg[2], g[0], g[1], g[2]], dt=ti.f64)
                    for a in ti.static(range(6)):
                        acc[21 + a] += w * J[a] * d
                        for b in ti.static(range(a, 6)):
                            acc[a * 6 - a * (a - 1) // 2 + b - a] += w * J[a] * J[b]
                else:
                    acc[27] += 0.5 * delta * cutoff
                if inside == 1 and d <= delta:
                    acc[28] += 1.0
                    acc[29] += d * d
        for k in ti.static(range(NTERMS)):
            out[c, k] = acc[k]


def upload_field(rt, packed):
    a = ti.ndarray(ti.f64, shape=packed.shape)
    a.from_numpy(packed)
    return a


class RegisterPlan:
    def __init__(self, rt, p, packed, shape, origin, res, delta, cutoff):
        if isinstance(p, np.ndarray):
            self.p = ti.ndarray(ti.f64, shape=p.shape)
            self.p.from_numpy(p)
        else:  # already on the device (a points plan's valid_points)
            if p.dtype != ti.f64 or len(p.shape) != 2 or p.shape[1] != 3:
                raise ValueError(f"device points must be a float64 (N, 3) Taichi ndarray, got {p.dtype} {p.shape}")
            self.p = p
        self.packed = packed
        # a numpy output: Taichi writes it in place on the CPU (and copies it back from a GPU),
        # ~0.4 ms cheaper a call than an ndarray's to_numpy()
        self.out = np.zeros((-(-p.shape[0] // CHUNK), NTERMS))
        self.args = (shape[0], shape[1], shape[2], _vec3(*origin), res, delta, cutoff)

    def normal_equations(self, T):
        _accumulate(self.p, ti.Matrix(np.asarray(T, np.float64)[:3, :4], dt=ti.f64), self.packed, *self.args, self.out)
        return self.out.sum(axis=0)
