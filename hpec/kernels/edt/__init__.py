"""Exact squared Euclidean distance transform of a 3-D occupancy mask, in voxels.

``squared_distance(occupied, backend=..., device=...)`` returns int64 (X, Y, Z): the squared
distance from each voxel to the nearest occupied voxel (0 on them). The numpy backend is
scipy's ``distance_transform_edt`` (the reference); Taichi and Warp run Felzenszwalb and
Huttenlocher's separable algorithm (the lower envelope of parabolas along x, then y, then z, one
thread per line, float64 intersections, integer results), so every backend returns the same
integers. A mask with no occupied voxel has no distances: an error.
"""

from __future__ import annotations

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module

INF = np.int64(1) << 40  # "no occupied voxel on this line yet"; larger than any squared distance here


def check_mask(occ) -> np.ndarray:
    m = np.asarray(occ)
    if m.dtype != np.bool_ and m.dtype != np.uint8:
        raise TypeError(f"occupied must be a bool or uint8 3-D mask, got {m.dtype}")
    if m.ndim != 3 or m.size == 0:
        raise ValueError(f"occupied must be a non-empty 3-D mask, got shape {m.shape}")
    if not m.any():
        raise ValueError("occupied has no occupied voxel: no distances to take")
    if max(m.shape) > 1 << 16:
        raise ValueError(f"grid sides up to 65536 voxels, got {m.shape}")
    return np.ascontiguousarray(m != 0)


def squared_distance(occupied, *, backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    m = check_mask(occupied)
    rt = backends.get_runtime(backend, device)
    return backend_module(__name__, rt.backend).squared_distance(rt, m)
