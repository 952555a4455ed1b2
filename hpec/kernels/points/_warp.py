"""Warp disparity points (package docstring): a thread per pixel."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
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
def _row_counts(points: wp.array2d(dtype=wp.float32), w: int, counts: wp.array(dtype=wp.int32)):
    # a thread an image row: its pixels with a point (a NaN row has a NaN z)
    y = wp.tid()
    c = int(0)
    for x in range(w):
        if not wp.isnan(points[y * w + x, 2]):
            c += 1
    counts[y] = c


@wp.kernel(enable_backward=False)
def _row_offsets(counts: wp.array(dtype=wp.int32), offsets: wp.array(dtype=wp.int32)):
    # one thread: the rows' exclusive prefix sum, the total last (a few hundred rows)
    acc = int(0)
    for y in range(counts.shape[0]):
        offsets[y] = acc
        acc += counts[y]
    offsets[counts.shape[0]] = acc


@wp.kernel(enable_backward=False)
def _gather(points: wp.array2d(dtype=wp.float32), offsets: wp.array(dtype=wp.int32), w: int, stride: int,
            out: wp.array2d(dtype=wp.float64)):
    # a thread an image row: its points numbered from the row's offset, every stride-th kept
    y = wp.tid()
    idx = offsets[y]
    for x in range(w):
        i = y * w + x
        if not wp.isnan(points[i, 2]):
            if idx % stride == 0:
                j = idx // stride
                out[j, 0] = wp.float64(points[i, 0])
                out[j, 1] = wp.float64(points[i, 1])
                out[j, 2] = wp.float64(points[i, 2])
            idx += 1


class PointsPlan:
    def __init__(self, rt, shape, q, inv16, limit):
        self.rt, self.dev, self.shape = rt, rt.device, shape
        self.q, self.inv16, self.limit = wp.mat44(*q.ravel().tolist()), int(inv16), float(limit)
        self.disp = wp.zeros(shape, dtype=wp.int16, device=self.dev)
        self.points = wp.zeros((shape[0] * shape[1], 3), dtype=wp.float32, device=self.dev)
        self.counts = wp.zeros(shape[0], dtype=wp.int32, device=self.dev)
        self.offsets = wp.zeros(shape[0] + 1, dtype=wp.int32, device=self.dev)

    def upload(self, disp16):
        wp.copy(self.disp, wp.array(host_disparity(disp16, self.shape), dtype=wp.int16, device=self.dev))

    def run(self, R=None, t=None, disp=None):
        src = self.disp if disp is None else self._own(disp)
        Rm, tv = pose_f32(R, t)
        wp.launch(_points, dim=self.shape, device=self.dev,
                  inputs=[src, self.q, wp.mat33(*Rm.ravel().tolist()), wp.vec3(*tv.tolist()), self.inv16, self.limit,
                          self.points])

    def _own(self, disp):
        if not isinstance(disp, wp.array) or disp.dtype != wp.int16 or tuple(disp.shape) != self.shape:
            raise ValueError(f"disparity must be an int16 {self.shape} Warp array, got {type(disp).__name__}")
        if wp.get_device(disp.device) != wp.get_device(self.dev):
            raise ValueError(f"disparity is on {disp.device}, the plan on {self.dev}")
        return disp

    def fetch(self) -> np.ndarray:
        return self.points.numpy()

    def valid_points(self, stride: int = 1):
        """(count, (m, 3) float64 device array): the rows with a point numbered in row order,
        every ``stride``-th kept (a row's count, one thread's prefix sum over the rows, then a
        gather: deterministic, the same rows and order as the host's ``flatnonzero``); one
        number read back."""
        stride, (h, w) = check_stride(stride), self.shape
        wp.launch(_row_counts, dim=h, inputs=[self.points, w, self.counts], device=self.dev)
        wp.launch(_row_offsets, dim=1, inputs=[self.counts, self.offsets], device=self.dev)
        n = int(self.offsets[h : h + 1].numpy()[0])
        if n == 0:
            return 0, np.zeros((0, 3))
        out = wp.empty((-(-n // stride), 3), dtype=wp.float64, device=self.dev)
        wp.launch(_gather, dim=h, inputs=[self.points, self.offsets, w, stride, out], device=self.dev)
        return n, out
