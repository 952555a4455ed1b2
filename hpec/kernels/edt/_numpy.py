"""The reference: scipy.ndimage.distance_transform_edt, squared and rounded to integers."""

from __future__ import annotations

import numpy as np


def squared_distance(rt, m: np.ndarray) -> np.ndarray:
    from scipy.ndimage import distance_transform_edt

    d = distance_transform_edt(~m)
    return np.rint(d * d).astype(np.int64)
