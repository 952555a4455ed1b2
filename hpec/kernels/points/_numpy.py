"""numpy reference for the disparity points (package docstring): float32, in the order the
Taichi and Warp kernels use."""

from __future__ import annotations

import numpy as np

from hpec.kernels.points import check_stride, host_disparity, pose_f32
from hpec.kernels.sgm.params import DISP_SCALE


def points(disp16: np.ndarray, q: np.ndarray, inv16: int, limit: np.float32, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    h, w = disp16.shape
    f = np.float32
    y, x = np.mgrid[0:h, 0:w].astype(f)
    d = disp16.astype(f) / f(DISP_SCALE)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        X, Y, Z, W = (((q[i, 0] * x + q[i, 1] * y) + q[i, 2] * d) + q[i, 3] for i in range(4))
        px, py, pz = X / W, Y / W, Z / W
        ok = (disp16 != inv16) & (d > 0) & np.isfinite(px) & np.isfinite(py) & np.isfinite(pz) & (pz <= limit)
        out = np.stack([((R[i, 0] * px + R[i, 1] * py) + R[i, 2] * pz) + t[i] for i in range(3)], axis=-1)
    out[~ok] = np.nan
    return out.reshape(-1, 3).astype(f)


class PointsPlan:
    def __init__(self, rt, shape, q, inv16, limit):
        self.shape, self.q, self.inv16, self.limit = shape, q, inv16, limit
        self.disp = np.zeros(shape, np.int16)
        self.points = np.zeros((shape[0] * shape[1], 3), np.float32)

    def upload(self, disp16):
        self.disp = host_disparity(disp16, self.shape)

    def run(self, R=None, t=None, disp=None):
        src = self.disp if disp is None else host_disparity(disp, self.shape)
        self.points = points(src, self.q, self.inv16, self.limit, *pose_f32(R, t))

    def fetch(self) -> np.ndarray:
        return self.points.copy()

    def valid_points(self, stride: int = 1):
        return valid_rows(self.points, check_stride(stride))


def valid_rows(points: np.ndarray, stride: int):
    """(count of rows with a point, every ``stride``-th of them in row order as (m, 3) float64):
    the reference of the plans' ``valid_points``."""
    ok = np.flatnonzero(~np.isnan(points[:, 2]))
    return int(ok.size), points[ok[::stride]].astype(np.float64)
