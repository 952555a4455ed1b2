"""The reference: scipy.ndimage.distance_transform_edt, squared and rounded to integers."""

from __future__ import annotations

import numpy as np


def squared_distance(rt, m: np.ndarray, radius=None) -> np.ndarray:
    from scipy.ndimage import distance_transform_edt

    d = distance_transform_edt(~m)
    sq = np.rint(d * d).astype(np.int64)
    return sq if radius is None else np.minimum(sq, np.int64(radius + 1) ** 2)  # the truncation's definition


def field_rows(rt, m: np.ndarray, res: float, radius=None) -> np.ndarray:
    d = np.sqrt(squared_distance(rt, m, radius).astype(np.float64)) * res
    rows = np.empty(m.shape + (4,))
    rows[..., 0] = d
    for a, g in enumerate(np.gradient(d, res)):
        rows[..., 1 + a] = g
    return rows.reshape(-1, 4)
