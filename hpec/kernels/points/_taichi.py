"""Taichi disparity points (package docstring): a thread per pixel."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels import _taichi_host as host
from hpec.kernels.points import check_stride, host_disparity, pose_f32
from hpec.kernels.sgm.params import DISP_SCALE

ti = import_taichi()


@ti.kernel
def _points(disp: ti.types.ndarray(dtype=ti.i16, ndim=2), q: ti.types.ndarray(dtype=ti.f32, ndim=2),
            r00: ti.f32, r01: ti.f32, r02: ti.f32, r10: ti.f32, r11: ti.f32, r12: ti.f32, r20: ti.f32, r21: ti.f32,
            r22: ti.f32, t0: ti.f32, t1: ti.f32, t2: ti.f32, inv16: ti.i32,
            limit: ti.f32, out: ti.types.ndarray(dtype=ti.f32, ndim=2)):
    h, w = disp.shape[0], disp.shape[1]
    rot = ti.Matrix([[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]], ti.f32)
    tr = ti.Vector([t0, t1, t2], ti.f32)
    for y, x in ti.ndrange(h, w):
        i = y * w + x
        d16 = ti.cast(disp[y, x], ti.i32)
        fx = ti.cast(x, ti.f32)
        fy = ti.cast(y, ti.f32)
        d = ti.cast(d16, ti.f32) / ti.cast(DISP_SCALE, ti.f32)
        v = ti.Vector([0.0, 0.0, 0.0, 0.0], ti.f32)
        for r in ti.static(range(4)):
            v[r] = ((q[r, 0] * fx + q[r, 1] * fy) + q[r, 2] * d) + q[r, 3]
        o = ti.Vector([ti.math.nan, ti.math.nan, ti.math.nan], ti.f32)
        if d16 != inv16 and d > 0.0 and v[3] != 0.0:
            p = ti.Vector([v[0] / v[3], v[1] / v[3], v[2] / v[3]], ti.f32)
            fin = not (ti.math.isinf(p[0]) or ti.math.isnan(p[0]) or ti.math.isinf(p[1]) or ti.math.isnan(p[1])
                       or ti.math.isinf(p[2]) or ti.math.isnan(p[2]))
            if fin and p[2] <= limit:
                for r in ti.static(range(3)):
                    o[r] = ((rot[r, 0] * p[0] + rot[r, 1] * p[1]) + rot[r, 2] * p[2]) + tr[r]
        for r in ti.static(range(3)):
            out[i, r] = o[r]


@ti.kernel
def _row_offsets(points: ti.types.ndarray(dtype=ti.f32, ndim=2), w: ti.i32,
                 offsets: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    # offsets[y + 1] = the pixels of row y with a point (a thread a row), then one serial pass
    # turns them into the rows' exclusive prefix sum, the total last
    h = offsets.shape[0] - 1
    for y in range(h):
        c = 0
        for x in range(w):
            if not ti.math.isnan(points[y * w + x, 2]):
                c += 1
        offsets[y + 1] = c
    ti.loop_config(serialize=True)
    for y in range(h + 1):
        if y == 0:
            offsets[0] = 0
        else:
            offsets[y] += offsets[y - 1]


@ti.kernel
def _gather(points: ti.types.ndarray(dtype=ti.f32, ndim=2), offsets: ti.types.ndarray(dtype=ti.i32, ndim=1),
            w: ti.i32, stride: ti.i32, out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    # a thread an image row: its points numbered from the row's offset, every stride-th kept
    for y in range(offsets.shape[0] - 1):
        idx = offsets[y]
        for x in range(w):
            i = y * w + x
            if not ti.math.isnan(points[i, 2]):
                if idx % stride == 0:
                    j = idx // stride
                    for r in ti.static(range(3)):
                        out[j, r] = ti.cast(points[i, r], ti.f64)
                idx += 1


class PointsPlan:
    def __init__(self, rt, shape, q, inv16, limit):
        self.shape, self.inv16, self.limit = shape, int(inv16), float(limit)
        self.q = ti.ndarray(ti.f32, shape=(4, 4))
        host.from_numpy(self.q, q)
        self.disp = ti.ndarray(ti.i16, shape=shape)
        self.points = ti.ndarray(ti.f32, shape=(shape[0] * shape[1], 3))
        self.offsets = ti.ndarray(ti.i32, shape=shape[0] + 1)

    def upload(self, disp16):
        host.from_numpy(self.disp, host_disparity(disp16, self.shape))

    def run(self, R=None, t=None, disp=None):
        src = self.disp if disp is None else self._own(disp)
        # the pose as twelve scalars: two ndarray writes cost ~0.3 ms each on an H100's host, and a
        # matrix argument ~40 us a launch more than scalars in Taichi's Python (a vector: NOTES-slam)
        Rm, tv = pose_f32(R, t)
        _points(src, self.q, *(float(v) for v in Rm.ravel()), *(float(v) for v in tv), self.inv16, self.limit,
                self.points)

    def _own(self, disp):
        from taichi.lang._ndarray import Ndarray

        if not isinstance(disp, Ndarray) or disp.dtype != ti.i16 or tuple(disp.shape) != self.shape:
            raise ValueError(f"disparity must be an int16 {self.shape} Taichi ndarray, got {type(disp).__name__}")
        return disp

    def fetch(self) -> np.ndarray:
        return host.to_numpy(self.points)

    def valid_points(self, stride: int = 1):
        """(count, (m, 3) float64 device ndarray): as the Warp plan's (row counts, a serial
        prefix sum over the rows, a gather); one number read back."""
        stride, (h, w) = check_stride(stride), self.shape
        _row_offsets(self.points, w, self.offsets)
        n = int(self.offsets[h])
        if n == 0:
            return 0, np.zeros((0, 3))
        out = ti.ndarray(ti.f64, shape=(-(-n // stride), 3))
        _gather(self.points, self.offsets, w, stride, out)
        return n, out
