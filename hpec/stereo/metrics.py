"""Disparity error metrics with the Middlebury v3 evaluator's semantics.

Pixels whose ground truth is unknown (NaN) are excluded everywhere. Of the remaining pixels,
those where the method gives no disparity (NaN) are *invalid*; a valid estimate is *bad* when
``|d - gt| > threshold``. ``bad*_valid`` is bad over valid estimates; ``bad*_total`` counts
invalid pixels as bad, over all known pixels; ``avgerr`` is the mean absolute error over
valid estimates; ``density`` the fraction of known pixels with an estimate. All in percent
except avgerr (pixels).
"""

from __future__ import annotations

import numpy as np

THRESHOLDS = (0.5, 1.0, 2.0, 4.0)


def _key(t: float) -> str:
    return f"{t:g}".replace(".", "")  # 0.5 -> "05", 2.0 -> "2"


def evaluate(disparity: np.ndarray, gt: np.ndarray, thresholds=THRESHOLDS) -> dict[str, float]:
    """Scores of ``disparity`` against ``gt`` (both float (H, W), NaN = none / unknown).

    Returns keys ``bad{t}_valid``, ``bad{t}_total`` for each threshold (``bad05``, ``bad1``,
    ``bad2``, ``bad4``), ``invalid``, ``density`` (percent), ``avgerr`` (px) and ``known``
    (pixel count).
    """
    disparity = np.asarray(disparity)
    gt = np.asarray(gt)
    if disparity.shape != gt.shape:
        raise ValueError(f"disparity and gt must have the same shape, got {disparity.shape} and {gt.shape}")
    if disparity.ndim != 2:
        raise ValueError(f"disparity must be 2-D, got shape {disparity.shape}")
    if np.isinf(disparity).any():
        raise ValueError("disparity must be finite or NaN (invalid), got inf")
    known = np.isfinite(gt)
    n_known = int(known.sum())
    if n_known == 0:
        raise ValueError("gt has no known pixel")
    valid = known & np.isfinite(disparity)
    n_valid = int(valid.sum())
    err = np.abs(disparity[valid].astype(np.float64) - gt[valid].astype(np.float64))
    out: dict[str, float] = {"known": float(n_known)}
    for t in thresholds:
        bad = int((err > t).sum())
        out[f"bad{_key(t)}_valid"] = 100.0 * bad / n_valid if n_valid else float("nan")
        out[f"bad{_key(t)}_total"] = 100.0 * (bad + n_known - n_valid) / n_known
    out["invalid"] = 100.0 * (n_known - n_valid) / n_known
    out["density"] = 100.0 * n_valid / n_known
    out["avgerr"] = float(err.mean()) if n_valid else float("nan")
    return out
