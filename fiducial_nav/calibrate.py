"""Chessboard calibration with OpenCV: corner detection (``findChessboardCorners`` +
``cornerSubPix``) and ``calibrateCamera`` with OpenCV's 5-coefficient model (k1, k2, p1, p2, k3),
the model :class:`fiducial_nav.camera.Camera` implements."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fiducial_nav.camera import Camera


@dataclass
class Calibration:
    camera: Camera
    rms_px: float  # OpenCV's overall RMS reprojection error
    per_image_px: dict[str, float] = field(default_factory=dict)  # RMS per used image
    rejected: list[str] = field(default_factory=list)  # images where the pattern was not found


def parse_pattern(text: str) -> tuple[int, int]:
    """'9x6' -> (9, 6): inner corners per row and per column, as OpenCV counts them."""
    try:
        c, r = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"pattern must be COLSxROWS inner corners, e.g. 9x6; got {text!r}") from None
    if c < 2 or r < 2:
        raise ValueError(f"pattern needs at least 2x2 inner corners, got {text!r}")
    return c, r


def find_corners(image, pattern: tuple[int, int]) -> np.ndarray | None:
    """(cols*rows, 2) float32 sub-pixel corners in OpenCV's order, or None if not found."""
    import cv2

    from fiducial_nav.detect import grey

    img = grey(image)
    ok, corners = cv2.findChessboardCorners(img, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not ok:
        return None
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    corners = cv2.cornerSubPix(img, corners, (5, 5), (-1, -1), crit)
    return corners.reshape(-1, 2)


def calibrate(images, pattern: tuple[int, int], square: float, names=None, min_views: int = 3) -> Calibration:
    """Intrinsics and distortion from chessboard views (a list of grey or colour uint8 images
    of one size). ``square`` is the side of a square in metres. Views where the pattern is not
    found are listed in ``rejected``; fewer than ``min_views`` usable views is an error."""
    import cv2

    if not (isinstance(square, (int, float)) and np.isfinite(square) and square > 0):
        raise ValueError(f"square must be a positive side length in metres, got {square!r}")
    images = list(images)
    if not images:
        raise ValueError("no images given")
    names = list(names) if names is not None else [f"image {i}" for i in range(len(images))]
    cols, rows = pattern
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    size = None
    objs, imgs, used, rejected = [], [], [], []
    for name, im in zip(names, images):
        h, w = im.shape[:2]
        if size is None:
            size = (w, h)
        elif size != (w, h):
            raise ValueError(f"{name}: size {w}x{h} differs from the first image's {size[0]}x{size[1]}")
        c = find_corners(im, pattern)
        if c is None:
            rejected.append(name)
            continue
        objs.append(obj)
        imgs.append(c.astype(np.float32))
        used.append(name)
    if len(used) < min_views:
        raise ValueError(f"the {cols}x{rows} pattern was found in {len(used)} of {len(images)} images; "
                         f"at least {min_views} needed")
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(objs, imgs, size, None, None)
    per = {}
    for name, o, im, rv, tv in zip(used, objs, imgs, rvecs, tvecs):
        p, _ = cv2.projectPoints(o, rv, tv, K, dist)
        per[name] = float(np.sqrt(np.mean(np.sum((p.reshape(-1, 2) - im) ** 2, axis=1))))
    cam = Camera.from_matrix(K, dist.ravel()[:5], size=size)
    return Calibration(cam, float(rms), per, rejected)


def load_images(paths) -> tuple[list[np.ndarray], list[str]]:
    import cv2

    imgs, names = [], []
    for p in paths:
        p = Path(p)
        im = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if im is None:
            raise ValueError(f"{p}: not a readable image")
        imgs.append(im)
        names.append(str(p))
    return imgs, names
