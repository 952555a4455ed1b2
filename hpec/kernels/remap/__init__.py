"""Bilinear remapping of a uint8 image through float32 maps (rectification on the device), as
OpenCV 5.1 computes ``cv2.remap(img, map_x, map_y, cv2.INTER_LINEAR)`` (constant border 0).

For a destination pixel with source position (x, y) = (map_x, map_y): ``a = x - floor(x)``,
``b = y - floor(y)`` (float32), the four taps p00, p01, p10, p11 at (floor(x), floor(y)) and
their right / lower neighbours (0 outside the image), then three float32 fused multiply-adds
``r0 = fma(a, p01 - p00, p00)``, ``r1 = fma(a, p11 - p10, p10)``, ``v = fma(b, r1 - r0, r0)``
and ``v`` rounded half to even into 0..255. That is what OpenCV's SIMD path computes (measured
equal on 5.8 M pixels of EuRoC frames through their rectification maps and on random maps
reaching 40 px outside; see studies/NOTES-slam.md); the fixed-point tables of older OpenCV give
other values. Taichi and Warp have no fma: they form each fma's product and sum in float64,
which is exact here (a float32 product fits a float64, and the sum's bits span under 53), so
one rounding to float32 is the fma's. Every backend therefore agrees bit for bit with numpy;
numpy is OpenCV itself (the reference), so a build of OpenCV that takes another path (no
AVX2/FMA) is where a difference would show.

The result can go straight into a stereo plan's int32 input buffers on the device
(``run(dst=plan.left)``), so a raw frame crosses to the device once and rectified images never
come back.
"""

from __future__ import annotations

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module
from hpec.kernels._checks import check_array
from hpec.kernels._cost import Cost


def _maps(map_x, map_y) -> tuple[np.ndarray, np.ndarray]:
    """The two float32 (cv2.CV_32FC1) maps, checked: 2-D, non-empty, finite, one shape."""
    mx = check_array("map_x", np.asarray(map_x), dtype=np.float32, ndim=2)
    my = check_array("map_y", np.asarray(map_y), dtype=np.float32, ndim=2)
    if mx.shape != my.shape:
        raise ValueError(f"maps must be two (H, W) arrays of one shape, got {mx.shape} and {my.shape}")
    if max(np.abs(mx).max(), np.abs(my).max()) >= 2**22:
        raise ValueError("map coordinates must lie within +-2^22 pixels")
    return mx, my


def plan(src_shape, map_x, map_y, *, backend: str = "numpy", device: str = "cpu"):
    """A plan for (H, W) uint8 sources and the maps' (h, w) output: ``upload(img)`` (host uint8
    (H, W)), ``run(dst=None)`` (``dst``: an int32 (h, w) device array of the same backend, e.g. a
    stereo plan's ``left``; else the plan's own uint8 output), ``fetch()`` -> uint8 (h, w)."""
    sh, sw = (int(v) for v in src_shape)
    if sh < 1 or sw < 1:
        raise ValueError(f"src_shape must be (H, W) with H, W >= 1, got {tuple(src_shape)}")
    mx, my = _maps(map_x, map_y)
    rt = backends.get_runtime(backend, device)
    return backend_module(__name__, rt.backend).RemapPlan(rt, (sh, sw), mx, my)


def host_image(img, shape) -> np.ndarray:
    """``img`` as a contiguous uint8 host array of ``shape``, checked (a plan's upload)."""
    a = np.asarray(img)
    if a.dtype != np.uint8 or a.shape != tuple(shape):
        raise ValueError(f"image must be uint8 {tuple(shape)}, got {a.dtype} {a.shape}")
    return np.ascontiguousarray(a)


def remap(img, map_x, map_y, *, backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    """uint8 (h, w): ``img`` (uint8 (H, W)) sampled through the maps (module docstring)."""
    a = np.asarray(img)
    if a.dtype != np.uint8 or a.ndim != 2 or a.size == 0:
        raise ValueError(f"img must be a non-empty uint8 (H, W) image, got {a.dtype} {a.shape}")
    p = plan(a.shape, map_x, map_y, backend=backend, device=device)
    p.upload(a)
    p.run()
    return p.fetch()


def remap_cost(h: int, w: int) -> Cost:
    """Per output pixel: floor and fraction of two coordinates, 4 tap bounds tests and loads,
    3 fused multiply-adds and 3 subtractions, a rounding; reads 8 B of map and 4 B of image
    (cached neighbours), writes 1 B (4 into an int32 stereo buffer)."""
    px = h * w
    return Cost(ops={"fma": 3 * px, "fadd": 5 * px, "fcmp": 8 * px}, bytes_min=13 * px)
