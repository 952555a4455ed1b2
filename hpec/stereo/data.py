"""The real stereo pairs with ground truth: Middlebury 2001/2003 scenes and Motorcycle (2014).

The Middlebury files are read from ``$HPEC_DATA/middlebury`` (default ``../shared/data`` from
the project root); Motorcycle ships inside scikit-image. Ground truth is returned as float32
disparity in pixels with NaN where unknown.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SCENES = ("motorcycle", "tsukuba", "venus", "teddy", "cones")

# (left, right, ground truth of the left view, divisor of the stored value)
_MIDDLEBURY = {
    "tsukuba": ("im3.png", "im4.png", "disp3.pgm", 16.0),
    "venus": ("im2.png", "im6.png", "disp2.pgm", 8.0),
    "teddy": ("im2.png", "im6.png", "disp2.png", 4.0),
    "cones": ("im2.png", "im6.png", "disp2.png", 4.0),
}


def data_dir() -> Path:
    """``$HPEC_DATA`` or ``../shared/data`` beside the project root."""
    env = os.environ.get("HPEC_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared" / "data"


@dataclass(frozen=True)
class StereoPair:
    name: str
    left: np.ndarray  # (H, W, 3) uint8 RGB
    right: np.ndarray
    gt: np.ndarray  # (H, W) float32 disparity of the left view, NaN unknown

    @property
    def max_disparity(self) -> float:
        return float(np.nanmax(self.gt))


def load_pair(name: str) -> StereoPair:
    """Load a scene by name (one of :data:`SCENES`).

    Raises:
        ValueError: unknown scene.
        FileNotFoundError: the data folder lacks the scene (message names the folder).
    """
    import cv2

    if name not in SCENES:
        raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {name!r}")
    if name == "motorcycle":
        from skimage import data

        left, right, disp = data.stereo_motorcycle()
        gt = disp.astype(np.float32)
        gt[~np.isfinite(gt)] = np.nan
        return StereoPair(name, left, right, gt)
    folder = data_dir() / "middlebury" / name
    lf, rf, gf, scale = _MIDDLEBURY[name]
    paths = [folder / f for f in (lf, rf, gf)]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"Middlebury scene {name!r} not found: missing {', '.join(missing)} (set HPEC_DATA)")
    left = cv2.cvtColor(cv2.imread(str(paths[0]), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    right = cv2.cvtColor(cv2.imread(str(paths[1]), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    raw = cv2.imread(str(paths[2]), cv2.IMREAD_UNCHANGED).astype(np.float32)
    gt = raw / np.float32(scale)
    gt[raw == 0] = np.nan
    return StereoPair(name, left, right, gt)


def euroc_640x480() -> tuple[np.ndarray, np.ndarray]:
    """The first EuRoC pair of ``$HPEC_DATA/euroc_v1_01``, rectified from its calibration and
    centre-cropped to 640x480 (uint8 left, right); ``$HPEC_STEREO_PAIR`` names an ``.npz`` with
    ``left`` and ``right`` to use instead (a machine without OpenCV)."""
    pair = os.environ.get("HPEC_STEREO_PAIR")
    if pair:
        with np.load(pair) as f:
            return f["left"], f["right"]
    import cv2

    from hpec.stereo import geometry as g

    mav0 = data_dir() / "euroc_v1_01" / "mav0"
    files = sorted((mav0 / "cam0" / "data").glob("*.png"))
    if not files:
        raise FileNotFoundError(f"EuRoC frames not found under {mav0} (set HPEC_DATA)")
    left = cv2.imread(str(files[0]), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(mav0 / "cam1" / "data" / files[0].name), cv2.IMREAD_GRAYSCALE)
    lr, rr = g.Rectifier(g.load_euroc(mav0)).rectify(left, right)
    x0 = (lr.shape[1] - 640) // 2
    return np.ascontiguousarray(lr[:480, x0 : x0 + 640]), np.ascontiguousarray(rr[:480, x0 : x0 + 640])
