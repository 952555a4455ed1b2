"""Stereo geometry: calibration, rectification (OpenCV ``stereoRectify`` +
``initUndistortRectifyMap``), disparity -> depth -> 3D points (reprojection matrix Q) -> an
Open3D point cloud, and a loader for the EuRoC MAV ``sensor.yaml`` pair."""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hpec.kernels._checks import real_array


def _matrix(name: str, a, shape) -> np.ndarray:
    a = real_array(name, a)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite")
    return a


@dataclass(frozen=True)
class StereoCalibration:
    """Two pinhole cameras with OpenCV distortion; (R, T) take points from the left camera's
    frame to the right camera's (``x_right = R @ x_left + T``), as ``cv2.stereoRectify`` wants."""

    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    image_size: tuple[int, int]  # (width, height)

    def __post_init__(self):
        for name in ("K1", "K2"):
            _matrix(name, getattr(self, name), (3, 3))
        _matrix("R", self.R, (3, 3))
        _matrix("T", np.ravel(self.T), (3,))
        for name in ("D1", "D2"):
            d = np.ravel(getattr(self, name))
            if d.size not in (4, 5, 8) or not np.isfinite(d).all():
                raise ValueError(f"{name} must hold 4, 5 or 8 finite distortion coefficients, got {d.size}")
        if not np.allclose(self.R @ self.R.T, np.eye(3), atol=1e-6) or np.linalg.det(self.R) < 0:
            raise ValueError("R must be a rotation matrix")
        w, h = self.image_size
        if w < 2 or h < 2:
            raise ValueError(f"image_size must be (width, height) of at least 2x2, got {self.image_size}")

    @property
    def baseline(self) -> float:
        return float(np.linalg.norm(self.T))


def _read_opencv_yaml(path: Path) -> dict:
    import cv2

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        raise ValueError(f"cannot read {path} as OpenCV YAML")
    try:
        def seq(node):
            return [node.at(i).real() for i in range(node.size())]

        tbs = fs.getNode("T_BS")
        out = {
            "T_BS": np.asarray(seq(tbs.getNode("data")), np.float64).reshape(int(tbs.getNode("rows").real()), int(tbs.getNode("cols").real())),
            "intrinsics": seq(fs.getNode("intrinsics")),
            "distortion": seq(fs.getNode("distortion_coefficients")),
            "resolution": [int(v) for v in seq(fs.getNode("resolution"))],
            "model": fs.getNode("distortion_model").string(),
        }
    finally:
        fs.release()
    if out["T_BS"].shape != (4, 4) or len(out["intrinsics"]) != 4 or len(out["resolution"]) != 2:
        raise ValueError(f"{path}: expected T_BS 4x4, intrinsics [fu, fv, cu, cv] and resolution [w, h]")
    if out["model"] != "radial-tangential":
        raise ValueError(f"{path}: distortion model {out['model']!r} is not radial-tangential")
    return out


def load_euroc(mav0: str | Path) -> StereoCalibration:
    """cam0 (left) and cam1 (right) of an EuRoC ``mav0`` folder as a :class:`StereoCalibration`."""
    mav0 = Path(mav0)
    cams = []
    for cam in ("cam0", "cam1"):
        path = mav0 / cam / "sensor.yaml"
        if not path.is_file():
            raise FileNotFoundError(f"EuRoC calibration not found: {path}")
        cams.append(_read_opencv_yaml(path))
    (c0, c1) = cams
    if c0["resolution"] != c1["resolution"]:
        raise ValueError(f"cam0 and cam1 resolutions differ: {c0['resolution']} and {c1['resolution']}")

    def K(c):
        fu, fv, cu, cv = c["intrinsics"]
        return np.array([[fu, 0, cu], [0, fv, cv], [0, 0, 1]], np.float64)

    # T_BS maps sensor to body; left -> right is T_S1_B @ T_B_S0.
    t = np.linalg.inv(c1["T_BS"]) @ c0["T_BS"]
    return StereoCalibration(K(c0), np.asarray(c0["distortion"]), K(c1), np.asarray(c1["distortion"]),
                             t[:3, :3], t[:3, 3], tuple(c0["resolution"]))


class Rectifier:
    """Rectification maps for a calibration; ``rectify`` warps a raw pair into row-aligned views.

    ``alpha`` is stereoRectify's free scaling (0: only valid pixels, 1: all source pixels).
    """

    def __init__(self, calib: StereoCalibration, alpha: float = 0.0):
        import cv2

        if not (0.0 <= alpha <= 1.0):
            raise ValueError(f"alpha must be in [0, 1], got {alpha}")
        self.calib = calib
        size = tuple(int(v) for v in calib.image_size)
        self.R1, self.R2, self.P1, self.P2, self.Q, self.roi1, self.roi2 = cv2.stereoRectify(
            calib.K1, np.ravel(calib.D1), calib.K2, np.ravel(calib.D2), size, calib.R, np.ravel(calib.T).reshape(3, 1),
            flags=cv2.CALIB_ZERO_DISPARITY, alpha=alpha)
        self._maps = [cv2.initUndistortRectifyMap(K, np.ravel(D), R, P, size, cv2.CV_32FC1)
                      for K, D, R, P in ((calib.K1, calib.D1, self.R1, self.P1), (calib.K2, calib.D2, self.R2, self.P2))]

    @property
    def maps(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The left and right (map_x, map_y) float32 rectification maps (``cv2.remap``'s)."""
        return self._maps

    @property
    def focal(self) -> float:
        return float(self.P1[0, 0])

    @property
    def baseline(self) -> float:
        """Metres between the rectified centres (from P2's -f * B term)."""
        return float(-self.P2[0, 3] / self.P2[0, 0])

    def check_pair(self, left, right) -> None:
        """Raises ValueError unless both are images of the calibration's size."""
        w, h = self.calib.image_size
        for name, im in (("left", left), ("right", right)):
            if not isinstance(im, np.ndarray) or im.shape[:2] != (h, w):
                got = im.shape if isinstance(im, np.ndarray) else type(im).__name__
                raise ValueError(f"{name} must be an image of {w}x{h} (the calibration's size), got {got}")

    def rectify(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import cv2

        self.check_pair(left, right)
        return tuple(cv2.remap(im, mx, my, cv2.INTER_LINEAR) for im, (mx, my) in zip((left, right), self._maps))


def depth_from_disparity(disparity: np.ndarray, focal: float, baseline: float) -> np.ndarray:
    """Depth (same units as ``baseline``) = focal * baseline / d; NaN where d is NaN or <= 0."""
    d = real_array("disparity", disparity).astype(np.float32)
    if d.ndim != 2:
        raise ValueError(f"disparity must be 2-D, got shape {d.shape}")
    if not (np.isfinite(focal) and focal > 0 and np.isfinite(baseline) and baseline > 0):
        raise ValueError(f"focal and baseline must be positive, got {focal} and {baseline}")
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.float32(focal * baseline) / d
    z[~(d > 0)] = np.nan
    return z


def points_from_disparity(disparity: np.ndarray, Q: np.ndarray, image: np.ndarray | None = None,
                          max_depth: float | None = None):
    """3D points (N, 3) float64 in the rectified left camera's frame, and their colours (N, 3)
    in [0, 1] when ``image`` is given; pixels with no disparity (NaN or <= 0) are left out."""
    import cv2

    d = real_array("disparity", disparity).astype(np.float32)
    if d.ndim != 2:
        raise ValueError(f"disparity must be 2-D, got shape {d.shape}")
    Q = _matrix("Q", Q, (4, 4))
    if max_depth is not None and (isinstance(max_depth, bool) or not isinstance(max_depth, numbers.Real)
                                  or not 0 < max_depth < float("inf")):
        raise ValueError(f"max_depth must be None or a positive finite depth, got {max_depth!r}")
    valid = d > 0
    xyz = cv2.reprojectImageTo3D(np.where(valid, d, 0).astype(np.float32), Q)
    valid &= np.isfinite(xyz).all(axis=2)
    if max_depth is not None:
        valid &= xyz[..., 2] <= max_depth
    pts = xyz[valid].astype(np.float64)
    if image is None:
        return pts, None
    image = np.asarray(image)
    if image.dtype.kind not in "uf" or image.ndim not in (2, 3):
        raise TypeError(f"image must be a grey or colour (H, W[, C]) array of unsigned integers or floats, got "
                        f"{image.dtype} {image.shape}")
    if image.shape[:2] != d.shape:
        raise ValueError(f"image must match the disparity's shape {d.shape}, got {image.shape[:2]}")
    img = image if image.ndim == 3 else np.repeat(image[..., None], 3, axis=2)
    scale = 255.0 if img.dtype == np.uint8 else float(np.iinfo(img.dtype).max) if img.dtype.kind == "u" else 1.0
    return pts, img[valid][:, :3].astype(np.float64) / scale


def point_cloud(points: np.ndarray, colors: np.ndarray | None = None):
    """An ``open3d.geometry.PointCloud`` of (N, 3) points (and colours in [0, 1])."""
    import open3d as o3d

    pts = np.asarray(points, np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError("points must be finite")
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    if colors is not None:
        c = np.asarray(colors, np.float64)
        if c.shape != pts.shape or not ((c >= 0) & (c <= 1)).all():
            raise ValueError(f"colors must be (N, 3) in [0, 1] like the points {pts.shape}, got {c.shape}")
        pc.colors = o3d.utility.Vector3dVector(c)
    return pc
