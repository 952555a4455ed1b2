"""Warp disparity points (package docstring): a thread per pixel."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels._warp_launch import Relauncher
from hpec.kernels.points import check_stride, host_disparity, pose_f32
from hpec.kernels.sgm.params import DISP_SCALE

wp = import_warp()


@wp.kernel(enable_backward=False)
def _points(disp: wp.array2d(dtype=wp.int16), q: wp.mat44, rot: wp.mat33, tr: wp.vec3, inv16: int,
            limit: float, out: wp.array2d(dtype=wp.float32)):
    y, x = wp.tid()
    w = disp.shape[1]
    i = y * w + x
    d16 = int(disp[y, x])
    fx = float(x)
    fy = float(y)
    d = float(d16) / float(DISP_SCALE)
    X = ((q[0, 0] * fx + q[0, 1] * fy) + q[0, 2] * d) + q[0, 3]
    Y = ((q[1, 0] * fx + q[1, 1] * fy) + q[1, 2] * d) + q[1, 3]
    Z = ((q[2, 0] * fx + q[2, 1] * fy) + q[2, 2] * d) + q[2, 3]
    W = ((q[3, 0] * fx + q[3, 1] * fy) + q[3, 2] * d) + q[3, 3]
    nan = wp.nan
    ox = nan
    oy = nan
    oz = nan
    if d16 != inv16 and d > 0.0 and W != 0.0:
        px = X / W
        py = Y / W
        pz = Z / W
        if wp.isfinite(px) and wp.isfinite(py) and wp.isfinite(pz) and pz <= limit:
            ox = ((rot[0, 0] * px + rot[0, 1] * py) + rot[0, 2] * pz) + tr[0]
            oy = ((rot[1, 0] * px + rot[1, 1] * py) + rot[1, 2] * pz) + tr[1]
            oz = ((rot[2, 0] * px + rot[2, 1] * py) + rot[2, 2] * pz) + tr[2]
    out[i, 0] = ox
    out[i, 1] = oy
    out[i, 2] = oz


@wp.kernel(enable_backward=False)
def _flags(points: wp.array2d(dtype=wp.float32), flags: wp.array(dtype=wp.int32)):
    # 1 where the pixel has a point (a NaN row has a NaN z)
    i = wp.tid()
    flags[i] = wp.where(wp.isnan(points[i, 2]), 0, 1)


@wp.kernel(enable_backward=False)
def _gather(points: wp.array2d(dtype=wp.float32), flags: wp.array(dtype=wp.int32), rank: wp.array(dtype=wp.int32),
            stride: int, out: wp.array2d(dtype=wp.float64)):
    # a thread a pixel: the point of rank r (the flags' inclusive prefix sum less one) kept when
    # r is a multiple of stride
    i = wp.tid()
    r = rank[i] - 1
    if flags[i] == 1 and r % stride == 0:
        j = r // stride
        out[j, 0] = wp.float64(points[i, 0])
        out[j, 1] = wp.float64(points[i, 1])
        out[j, 2] = wp.float64(points[i, 2])


class PointsPlan:
    def __init__(self, rt, shape, q, inv16, limit):
        self.rt, self.dev, self.shape = rt, rt.device, shape
        self.q, self.inv16, self.limit = wp.mat44(*q.ravel().tolist()), int(inv16), float(limit)
        self.disp = wp.zeros(shape, dtype=wp.int16, device=self.dev)
        self.points = wp.zeros((shape[0] * shape[1], 3), dtype=wp.float32, device=self.dev)
        self.flags = wp.zeros(shape[0] * shape[1], dtype=wp.int32, device=self.dev)
        self.rank = wp.zeros(shape[0] * shape[1], dtype=wp.int32, device=self.dev)
        self.launch = Relauncher().launch  # recorded once, only the changed arguments set a frame

    def upload(self, disp16):
        wp.copy(self.disp, wp.array(host_disparity(disp16, self.shape), dtype=wp.int16, device=self.dev))

    def run(self, R=None, t=None, disp=None):
        src = self.disp if disp is None else self._own(disp)
        Rm, tv = pose_f32(R, t)
        self.launch(_points, self.shape, [src, self.q, wp.mat33(*Rm.ravel().tolist()), wp.vec3(*tv.tolist()),
                                          self.inv16, self.limit, self.points], self.dev)

    def _own(self, disp):
        if not isinstance(disp, wp.array) or disp.dtype != wp.int16 or tuple(disp.shape) != self.shape:
            raise ValueError(f"disparity must be an int16 {self.shape} Warp array, got {type(disp).__name__}")
        if wp.get_device(disp.device) != wp.get_device(self.dev):
            raise ValueError(f"disparity is on {disp.device}, the plan on {self.dev}")
        return disp

    def fetch(self) -> np.ndarray:
        return self.points.numpy()

    def valid_points(self, stride: int = 1):
        """(count, (m, 3) float64 device array): the pixels with a point ranked in pixel order by
        a prefix sum of their flags (``wp.utils.array_scan``: CUB on CUDA), every ``stride``-th
        gathered; deterministic, the same rows and order as the host's ``flatnonzero``; one
        number read back (the last prefix sum, the count)."""
        stride, n = check_stride(stride), self.flags.shape[0]
        self.launch(_flags, n, [self.points, self.flags], self.dev)
        wp.utils.array_scan(self.flags, self.rank, inclusive=True)
        total = int(self.rank[n - 1 : n].numpy()[0])
        if total == 0:
            return 0, np.zeros((0, 3))
        out = wp.empty((-(-total // stride), 3), dtype=wp.float64, device=self.dev)
        self.launch(_gather, n, [self.points, self.flags, self.rank, stride, out], self.dev)
        return total, out
