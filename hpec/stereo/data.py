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
