"""3D points from a stereo plan's fixed-point disparity, on the device that made it.

``disp16`` is the int16 disparity in 1/16 px that every SGM/BM plan returns (``min_d - 1``
scaled: no match). A pixel (x, y) with disparity d = disp16 / 16 > 0 goes through the
reprojection matrix Q of ``cv2.stereoRectify``: (X, Y, Z, W) = Q (x, y, d, 1), the point
(X, Y, Z) / W in the rectified left camera's frame, as ``cv2.reprojectImageTo3D``; then
optionally a pose (R, t), so the points come out in the world frame ready for the map. Every
pixel has a row of the (H * W, 3) float32 output; a pixel with no match, d <= 0, a W of zero
or a depth beyond ``max_depth`` gets a NaN row, which the map's insertion skips and counts
(:meth:`hpec.ogrid.OccupancyGrid.insert_point_cloud` takes the device array as it is).

All arithmetic is float32 in the same order on every backend (numpy is the reference); the
accelerated ones may contract a multiply and an add into one FMA, so they agree with numpy to
a few float32 ulps, not bit for bit (tests: 2e-6 relative).
"""

from __future__ import annotations

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module
from hpec.kernels._checks import check_count
from hpec.kernels._cost import Cost
from hpec.kernels.sgm.params import DISP_SCALE


def _matrix(name, m, shape) -> np.ndarray:
    a = np.asarray(m, np.float64)
    if a.shape != shape or not np.isfinite(a).all():
        raise ValueError(f"{name} must be a finite {shape[0]}x{shape[1]} matrix, got shape {a.shape}")
    return a


def plan(shape, Q, *, min_d: int = 0, max_depth: float | None = None, backend: str = "numpy", device: str = "cpu"):
    """A plan for (H, W) disparities: ``upload(disp16)`` (host int16), ``run(R=None, t=None,
    disp=None)`` (``disp``: a device int16 (H, W) array of the same backend and device, e.g. a
    stereo plan's :meth:`device_disparity`; else the uploaded one), ``fetch()`` -> (H * W, 3)
    float32 host points, ``points``, the device array itself, and ``valid_points(stride=1)`` ->
    (count of pixels with a point, every ``stride``-th of those points in pixel order as an
    (m, 3) float64 array on the device: what the localiser reads, without the whole (H * W, 3)
    array crossing to the host; an empty host array when there is none)."""
    h, w = (int(v) for v in shape)
    if h < 1 or w < 1:
        raise ValueError(f"shape must be (H, W) with H, W >= 1, got {tuple(shape)}")
    q = _matrix("Q", Q, (4, 4)).astype(np.float32)
    if isinstance(min_d, bool) or not isinstance(min_d, (int, np.integer)):
        raise TypeError(f"min_d must be an integer, got {min_d!r}")
    if max_depth is not None and not (isinstance(max_depth, (int, float)) and max_depth > 0 and np.isfinite(max_depth)):
        raise ValueError(f"max_depth must be a positive finite number or None, got {max_depth!r}")
    rt = backends.get_runtime(backend, device)
    limit = np.float32(np.inf if max_depth is None else max_depth)
    return backend_module(__name__, rt.backend).PointsPlan(rt, (h, w), q, (int(min_d) - 1) * DISP_SCALE, limit)


def host_disparity(disp16, shape) -> np.ndarray:
    """``disp16`` as a contiguous int16 host array of ``shape``, checked (a plan's upload)."""
    d = np.asarray(disp16)
    if d.dtype != np.int16 or d.shape != tuple(shape):
        raise ValueError(f"disparity must be int16 {tuple(shape)}, got {d.dtype} {d.shape}")
    return np.ascontiguousarray(d)


def check_stride(stride) -> int:
    """``valid_points``' stride, checked: an integer >= 1 (TypeError for a non-integer)."""
    return check_count("stride", stride)


def pose_f32(R=None, t=None) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) as float32 (3, 3) and (3,), identity and zero when not given; checked."""
    Rm = np.eye(3) if R is None else _matrix("R", R, (3, 3))
    tv = np.zeros(3) if t is None else np.asarray(t, np.float64)
    if tv.shape != (3,) or not np.isfinite(tv).all():
        raise ValueError(f"t must be 3 finite numbers, got shape {tv.shape}")
    return Rm.astype(np.float32), tv.astype(np.float32)


def disparity_points(disp16, Q, *, min_d: int = 0, max_depth: float | None = None, R=None, t=None,
                     backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    """(H * W, 3) float32 points of a host int16 disparity (module docstring), NaN rows where
    there is no point."""
    d = np.asarray(disp16)
    if d.dtype != np.int16:
        raise TypeError(f"disp16 must be int16 (1/16 px, as the stereo plans return), got {d.dtype}")
    if d.ndim != 2 or d.size == 0:
        raise ValueError(f"disp16 must be a non-empty (H, W) array, got shape {d.shape}")
    p = plan(d.shape, Q, min_d=min_d, max_depth=max_depth, backend=backend, device=device)
    p.upload(d)
    p.run(R, t)
    return p.fetch()


def points_cost(h: int, w: int) -> Cost:
    """Per frame: per pixel 16 multiply-adds and 3 divisions for Q, 9 FMAs and 3 adds for the
    pose, a few compares; reads 2 B, writes 12 B."""
    px = h * w
    return Cost(ops={"fma": 25 * px, "fadd": 3 * px, "fdiv": 3 * px, "fcmp": 4 * px}, bytes_min=14 * px)
