"""Binarisation for the fiducial detector, as OpenCV computes it: ``dark = img <= level`` (a
fixed grey level), or the adaptive mean threshold ``cv2.adaptiveThreshold(img, 1,
ADAPTIVE_THRESH_MEAN_C, THRESH_BINARY_INV, block, offset)``: dark where
``img - mean <= -floor(offset)``, ``mean`` the block x block box mean with replicated borders,
rounded to the nearest integer (an odd block has an odd area, so no ties). Taichi and Warp sum
the window separably in integers (rows, then columns), so every backend returns the same mask
bit for bit. The numpy backend is OpenCV itself (the reference)."""

from __future__ import annotations

import math

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module


def check_image(img) -> np.ndarray:
    a = np.asarray(img)
    if a.dtype != np.uint8:
        raise TypeError(f"image must be uint8, got {a.dtype}")
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"image must be a non-empty 2-D grey image, got shape {a.shape}")
    return np.ascontiguousarray(a)


def check_block(block) -> int:
    if isinstance(block, bool) or not isinstance(block, (int, np.integer)) or block < 3 or block % 2 == 0:
        raise ValueError(f"block must be an odd window of at least 3 pixels, got {block!r}")
    return int(block)


def plan(shape, *, method: str = "adaptive", block: int = 51, offset: float = 7.0, level: int = 127,
         backend: str = "numpy", device: str = "cpu"):
    """A plan: ``upload(img)``, ``run()``, ``fetch()`` -> uint8 mask (1 = dark)."""
    if method not in ("adaptive", "fixed"):
        raise ValueError(f"method must be 'adaptive' or 'fixed', got {method!r}")
    if not (isinstance(offset, (int, float)) and math.isfinite(offset)):
        raise ValueError(f"offset must be a finite number, got {offset!r}")
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= level <= 255:
        raise ValueError(f"level must be a grey level 0..255, got {level!r}")
    rt = backends.get_runtime(backend, device)
    h, w = (int(v) for v in shape)
    return backend_module(__name__, rt.backend).ThresholdPlan(rt, (h, w), method, check_block(block),
                                                              int(math.floor(offset)), int(level))


def dark_mask(img, *, method: str = "adaptive", block: int = 51, offset: float = 7.0, level: int = 127,
              backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    a = check_image(img)
    p = plan(a.shape, method=method, block=block, offset=offset, level=level, backend=backend, device=device)
    p.upload(a)
    p.run()
    return p.fetch()
