"""Pinhole camera with OpenCV's radial (k1, k2, k3) and tangential (p1, p2) distortion.

Conventions are OpenCV's (``cv2.projectPoints``, ``cv2.undistortPoints``): camera frame x right,
y down, z forward; normalised coordinates ``(x / z, y / z)``; the distortion maps normalised
coordinates to distorted normalised ones,

    r2 = x² + y²,  radial = 1 + k1 r2 + k2 r2² + k3 r2³
    x' = x radial + 2 p1 x y + p2 (r2 + 2 x²)
    y' = y radial + p1 (r2 + 2 y²) + 2 p2 x y

and pixels are ``u = fx x' + cx``, ``v = fy y' + cy``. Undistortion inverts it by OpenCV's
fixed-point iteration, run to convergence. Files are OpenCV FileStorage YAML
(``camera_matrix``, ``distortion_coefficients``, ``image_width``, ``image_height``), the fields
OpenCV's calibration sample writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hpec.kernels._checks import real_array


SCALAR_POINTS = 16  # undistort up to this many points on Python floats (numpy's call overhead dominates)


def _finite_array(a, name: str, last: int) -> np.ndarray:
    x = np.asarray(a)
    if x.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be a real numeric array, got dtype {x.dtype}")
    x = x.astype(np.float64)
    if x.ndim == 1 and x.shape[0] == last:
        x = x[None]
    if x.ndim != 2 or x.shape[1] != last:
        raise ValueError(f"{name} must have shape (N, {last}), got {np.asarray(a).shape}")
    if not np.isfinite(x).all():
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return x


@dataclass(frozen=True)
class Camera:
    """Intrinsics and distortion of one camera.

    Args:
        fx, fy: focal lengths in pixels (> 0).
        cx, cy: principal point in pixels.
        width, height: image size in pixels (> 0).
        dist: (k1, k2, p1, p2, k3), OpenCV's order; zeros for an ideal pinhole.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    dist: tuple[float, float, float, float, float] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    def __post_init__(self):
        for n in ("fx", "fy", "cx", "cy"):
            v = getattr(self, n)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise ValueError(f"{n} must be a finite number, got {v!r}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        for n in ("width", "height"):
            v = getattr(self, n)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise ValueError(f"{n} must be a positive integer, got {v!r}")
        d = tuple(float(v) for v in np.asarray(self.dist, np.float64).ravel())
        if len(d) != 5 or not all(math.isfinite(v) for v in d):
            raise ValueError(f"dist must be 5 finite numbers (k1, k2, p1, p2, k3), got {self.dist!r}")
        object.__setattr__(self, "dist", d)
        for n in ("fx", "fy", "cx", "cy"):
            object.__setattr__(self, n, float(getattr(self, n)))
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_matrix(cls, K, dist=None, size=(640, 480)) -> "Camera":
        """From a 3x3 camera matrix (no skew), OpenCV distortion (4, 5 or more coefficients;
        only k1 k2 p1 p2 k3 are modelled, others must be 0) and (width, height)."""
        K = real_array("K", K)
        if K.shape != (3, 3) or not np.isfinite(K).all():
            raise ValueError(f"K must be a finite 3x3 matrix, got shape {K.shape}")
        if abs(K[0, 1]) > 1e-12 or np.any(K[2] != [0, 0, 1]) or K[1, 0] != 0:
            raise ValueError("K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)")
        d = np.zeros(5) if dist is None else real_array("dist", dist).ravel()
        if not np.isfinite(d).all():
            raise ValueError("dist must be finite (no NaN or inf)")
        if d.size < 4:
            raise ValueError(f"dist needs at least 4 coefficients (k1, k2, p1, p2), got {d.size}")
        if d.size > 5 and np.any(d[5:] != 0):
            raise ValueError("only k1, k2, p1, p2, k3 are modelled; higher coefficients must be 0")
        d5 = np.zeros(5)
        d5[: min(5, d.size)] = d[:5]
        return cls(K[0, 0], K[1, 1], K[0, 2], K[1, 2], int(size[0]), int(size[1]), tuple(d5))

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_array(self) -> np.ndarray:
        return np.array(self.dist)

    @property
    def size(self) -> tuple[int, int]:
        return self.width, self.height

    # ------------------------------------------------------------------ the model

    def distort(self, xy) -> np.ndarray:
        """Distorted normalised coordinates (N, 2) of ideal normalised ones (N, 2)."""
        x = _finite_array(xy, "xy", 2)
        k1, k2, p1, p2, k3 = self.dist
        u, v = x[:, 0], x[:, 1]
        r2 = u * u + v * v
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        a1, a2, a3 = 2 * u * v, r2 + 2 * u * u, r2 + 2 * v * v
        return np.stack([u * radial + p1 * a1 + p2 * a2, v * radial + p1 * a3 + p2 * a1], axis=1)

    def project(self, points, R=None, t=None) -> np.ndarray:
        """Pixels (N, 2) of 3-D points (N, 3): camera-frame points, or world points with the
        world-to-camera rotation ``R`` (3x3) and translation ``t`` (3,). Points must lie in
        front of the camera (z > 0)."""
        p = _finite_array(points, "points", 3)
        if R is not None or t is not None:
            Rm = np.eye(3) if R is None else np.asarray(R, np.float64)
            tv = np.zeros(3) if t is None else np.asarray(t, np.float64).reshape(3)
            if Rm.shape != (3, 3):
                raise ValueError(f"R must be 3x3, got {Rm.shape}")
            p = p @ Rm.T + tv
        if np.any(p[:, 2] <= 0):
            raise ValueError(f"{int((p[:, 2] <= 0).sum())} points lie behind or on the camera plane (z <= 0)")
        d = self.distort(p[:, :2] / p[:, 2:3])
        return np.stack([self.fx * d[:, 0] + self.cx, self.fy * d[:, 1] + self.cy], axis=1)

    def undistort(self, pixels, iterations: int = 100, eps: float = 1e-15) -> np.ndarray:
        """Ideal normalised coordinates (N, 2) of pixels (N, 2), by OpenCV's fixed-point
        iteration ``x = (x_d - tangential(x)) / radial(x)`` until the step is below ``eps``
        (normalised units) or ``iterations`` are done (OpenCV stops after 5 by default)."""
        px = _finite_array(pixels, "pixels", 2)
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
            raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
        if px.shape[0] <= SCALAR_POINTS and any(self.dist):
            return self._undistort_scalar(px, iterations, eps)
        return self._undistort_vector(px, iterations, eps)

    def _undistort_vector(self, px, iterations, eps):
        k1, k2, p1, p2, k3 = self.dist
        xd = (px[:, 0] - self.cx) / self.fx
        yd = (px[:, 1] - self.cy) / self.fy
        x, y = xd.copy(), yd.copy()
        if not any(self.dist):
            return np.stack([x, y], axis=1)
        for _ in range(iterations):
            r2 = x * x + y * y
            icdist = 1 / (1 + ((k3 * r2 + k2) * r2 + k1) * r2)
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            xn, yn = (xd - dx) * icdist, (yd - dy) * icdist
            step = max(np.abs(xn - x).max(initial=0), np.abs(yn - y).max(initial=0))
            x, y = xn, yn
            if step < eps:
                break
        return np.stack([x, y], axis=1)

    def _undistort_scalar(self, px, iterations, eps):
        """:meth:`_undistort_vector`'s iteration on Python floats, the same operations in the same
        order (so the same bits): for a few points (a target's four centres) it is ~5x faster
        than numpy's per-call overhead."""
        k1, k2, p1, p2, k3 = self.dist
        ideal = [((u - self.cx) / self.fx, (v - self.cy) / self.fy) for u, v in px.tolist()]
        cur = ideal
        for _ in range(iterations):
            step, nxt = 0.0, []
            for (xd, yd), (x, y) in zip(ideal, cur):
                r2 = x * x + y * y
                icdist = 1 / (1 + ((k3 * r2 + k2) * r2 + k1) * r2)
                dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
                dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
                xn, yn = (xd - dx) * icdist, (yd - dy) * icdist
                step = max(step, abs(xn - x), abs(yn - y))
                nxt.append((xn, yn))
            cur = nxt
            if step < eps:
                break
        return np.array(cur, np.float64).reshape(-1, 2)

    def pixel_to_ray(self, pixels) -> np.ndarray:
        """Unit viewing rays (N, 3) in the camera frame through pixels (N, 2)."""
        n = self.undistort(pixels)
        r = np.concatenate([n, np.ones((n.shape[0], 1))], axis=1)
        return r / np.linalg.norm(r, axis=1, keepdims=True)

    def ray_to_pixel(self, rays) -> np.ndarray:
        """Pixels (N, 2) of viewing rays (N, 3) pointing forward (z > 0)."""
        return self.project(rays)

    # ------------------------------------------------------------------ files

    def save(self, path) -> None:
        """Write OpenCV FileStorage YAML (readable by ``cv2.FileStorage`` and OpenCV tools)."""
        import cv2

        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        if not fs.isOpened():
            raise OSError(f"cannot write {path}")
        fs.write("image_width", self.width)
        fs.write("image_height", self.height)
        fs.write("camera_matrix", self.K)
        fs.write("distortion_coefficients", self.dist_array.reshape(5, 1))
        fs.release()

    @classmethod
    def load(cls, path) -> "Camera":
        """Read a camera file written by :meth:`save` or by OpenCV's calibration tools."""
        import cv2

        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"camera file not found: {p}")
        try:
            fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
        except cv2.error as e:
            raise ValueError(f"{p}: not an OpenCV YAML/XML file ({str(e).splitlines()[-1]})") from None
        try:
            K = fs.getNode("camera_matrix").mat()
            d = fs.getNode("distortion_coefficients").mat()
            w, h = fs.getNode("image_width").real(), fs.getNode("image_height").real()
        finally:
            fs.release()
        if K is None or d is None or not (w > 0 and h > 0):
            raise ValueError(f"{p}: needs camera_matrix, distortion_coefficients, image_width and image_height")
        return cls.from_matrix(K, d, (int(w), int(h)))
