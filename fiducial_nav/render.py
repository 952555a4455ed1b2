"""Synthetic camera images of a planar target, for tests and studies.

Each pixel is the mean of ``supersample``² rays (OpenCV's convention: pixel (0, 0)'s centre is at
(0, 0)) traced through the full camera model (undistorted, so lens distortion is exact) to the
target plane, where the plate's albedo is looked up; then a lighting gradient, optical blur
(Gaussian, sigma in pixels), sensor noise (Gaussian, DN) and 8-bit quantisation. Only the
pixels near the plate's image are traced; the rest is the background (a grey level or a real
image, e.g. a EuRoC frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from fiducial_nav.camera import Camera
from fiducial_nav.so3 import is_rotation


@dataclass(frozen=True)
class Imaging:
    """Photometry of a rendered frame. ``black`` and ``white`` are the DN of albedo 0 and 1;
    ``gradient`` (gx, gy) scales brightness by ``1 + gx (u - cx) / width + gy (v - cy) / height``;
    ``blur`` and ``noise`` are sigmas in pixels and DN."""

    black: float = 25.0
    white: float = 225.0
    gradient: tuple[float, float] = (0.0, 0.0)
    blur: float = 0.0
    noise: float = 0.0
    supersample: int = 4

    def __post_init__(self):
        if not 0 <= self.black < self.white <= 255:
            raise ValueError(f"need 0 <= black < white <= 255, got {self.black}, {self.white}")
        if self.blur < 0 or self.noise < 0:
            raise ValueError("blur and noise sigmas must be >= 0")
        if isinstance(self.supersample, bool) or not isinstance(self.supersample, int) or not 1 <= self.supersample <= 16:
            raise ValueError(f"supersample must be an integer in 1..16, got {self.supersample!r}")


def _check_pose(R, t) -> tuple[np.ndarray, np.ndarray]:
    R = np.asarray(R, np.float64)
    t = np.asarray(t, np.float64).reshape(-1)
    if R.shape != (3, 3) or t.shape != (3,) or not (np.isfinite(R).all() and np.isfinite(t).all()):
        raise ValueError(f"pose needs a finite 3x3 R and 3-vector t, got {R.shape} and {t.shape}")
    if not is_rotation(R):
        raise ValueError("R must be a rotation matrix")
    return R, t


def _footprint(camera: Camera, R, t, hx: float, hy: float, margin: int = 3):
    """Pixel box (u0, v0, u1, v1) holding the plate's image, or the whole image when unsure."""
    s = np.linspace(-1, 1, 17)
    edge = np.concatenate([np.stack([s * hx, np.full_like(s, hy)], 1), np.stack([s * hx, np.full_like(s, -hy)], 1),
                           np.stack([np.full_like(s, hx), s * hy], 1), np.stack([np.full_like(s, -hx), s * hy], 1)])
    pts = np.concatenate([edge, np.zeros((edge.shape[0], 1))], 1) @ R.T + t
    full = (0, 0, camera.width, camera.height)
    if np.any(pts[:, 2] <= 1e-6):
        return full
    n = pts[:, :2] / pts[:, 2:3]
    if np.abs(n).max() > 3:  # far outside the field of view: the distortion polynomial misbehaves there
        return full
    px = camera.project(pts)
    u0, v0 = np.floor(px.min(0)).astype(int) - margin
    u1, v1 = np.ceil(px.max(0)).astype(int) + margin + 1
    return max(u0, 0), max(v0, 0), min(u1, camera.width), min(v1, camera.height)


def render_plane(camera: Camera, albedo: Callable[[np.ndarray, np.ndarray], np.ndarray], half_extent, R, t, *,
                 imaging: Imaging = Imaging(), background=None, rng=None) -> np.ndarray:
    """uint8 (height, width) image of a plane whose albedo (0..1, NaN off the plate) is
    ``albedo(x, y)`` in plane coordinates, within ``half_extent`` (hx, hy), at pose ``R, t``
    (plane to camera: X_cam = R X + t). ``background``: None (mid grey), a grey level, or a
    uint8 image of the camera's size."""
    R, t = _check_pose(R, t)
    H, W = camera.height, camera.width
    if background is None:
        bg = np.full((H, W), 128.0)
    elif np.ndim(background) == 0:
        bg = np.full((H, W), float(background))
    else:
        b = np.asarray(background)
        if b.shape != (H, W) or b.dtype != np.uint8:
            raise ValueError(f"background must be a uint8 ({H}, {W}) image, got {b.dtype} {b.shape}")
        bg = b.astype(np.float64)
    img = bg.copy()
    hx, hy = (float(v) for v in half_extent)
    u0, v0, u1, v1 = _footprint(camera, R, t, hx, hy)
    ss = imaging.supersample
    if u1 > u0 and v1 > v0:
        off = (np.arange(ss) + 0.5) / ss - 0.5
        us = (np.arange(u0, u1)[:, None] + off[None]).ravel()
        vs = (np.arange(v0, v1)[:, None] + off[None]).ravel()
        uu, vv = np.meshgrid(us, vs)
        n = camera.undistort(np.stack([uu.ravel(), vv.ravel()], 1), iterations=50, eps=1e-12)
        rays = np.concatenate([n, np.ones((n.shape[0], 1))], 1)
        normal = R[:, 2]
        denom = rays @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = (normal @ t) / denom
        hitp = rays * depth[:, None] - t
        local = hitp @ R  # R^T (X - t), row-wise
        a = albedo(local[:, 0], local[:, 1])
        a = np.where((depth > 0) & np.isfinite(depth), a, np.nan)
        val = imaging.black + (imaging.white - imaging.black) * a
        gx, gy = imaging.gradient
        val = val * (1 + gx * (uu.ravel() - camera.cx) / W + gy * (vv.ravel() - camera.cy) / H)
        h, w = v1 - v0, u1 - u0
        val = val.reshape(h, ss, w, ss)
        on = np.isfinite(val)
        cover = on.mean(axis=(1, 3))
        mean_on = np.where(on, val, 0).sum(axis=(1, 3)) / np.maximum(on.sum(axis=(1, 3)), 1)
        patch = img[v0:v1, u0:u1]
        img[v0:v1, u0:u1] = cover * mean_on + (1 - cover) * patch
    if imaging.blur > 0:
        import cv2

        img = cv2.GaussianBlur(img, (0, 0), imaging.blur, borderType=cv2.BORDER_REPLICATE)
    if imaging.noise > 0:
        rng = np.random.default_rng() if rng is None else rng
        img = img + rng.normal(0, imaging.noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def render_target(camera: Camera, target, R, t, **kw) -> np.ndarray:
    """:func:`render_plane` of a :class:`fiducial_nav.target.Target`."""
    return render_plane(camera, target.albedo, (target.plate_x, target.plate_y), R, t, **kw)


def chessboard(cols: int, rows: int, square: float):
    """(albedo, half_extent, corners (cols*rows, 3)) of a chessboard with ``cols`` x ``rows``
    inner corners (OpenCV's pattern size), a square's side ``square`` metres and a one-square
    white border; corners in OpenCV's order (row by row), centred on the plane's origin."""
    if cols < 2 or rows < 2:
        raise ValueError(f"a chessboard needs at least 2 x 2 inner corners, got {cols} x {rows}")
    hx, hy = (cols + 1) / 2 * square, (rows + 1) / 2 * square

    def albedo(x, y):
        i = np.floor((x + hx) / square)
        j = np.floor((y + hy) / square)
        dark = ((i + j) % 2 == 0)
        on = (np.abs(x) <= hx + square) & (np.abs(y) <= hy + square)
        board = (np.abs(x) < hx) & (np.abs(y) < hy)
        return np.where(on, np.where(board & dark, 0.0, 1.0), np.nan)

    gx, gy = np.meshgrid((np.arange(cols) - (cols - 1) / 2) * square, (np.arange(rows) - (rows - 1) / 2) * square)
    corners = np.stack([gx.ravel(), gy.ravel(), np.zeros(cols * rows)], 1)
    return albedo, (hx + square, hy + square), corners


def look_at(position, target=(0.0, 0.0, 0.0), up=(0.0, -1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of a target-to-camera pose for a camera at ``position`` (target frame) looking at
    ``target``, image up along ``up`` (the target's -y by default, so the print reads upright)."""
    c = np.asarray(position, np.float64)
    z = np.asarray(target, np.float64) - c
    z /= np.linalg.norm(z)
    x = np.cross(-np.asarray(up, np.float64), z)  # camera x = y (down, -up) x z
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ValueError("up is parallel to the viewing direction")
    x /= nx
    y = np.cross(z, x)
    Rc = np.stack([x, y, z])  # rows: camera axes in the target frame
    return Rc, -Rc @ c
