"""Cost model of OctoMap-style scan insertion: per ray, one DDA step per voxel crossed."""

from __future__ import annotations

import numpy as np

from hpec.kernels._cost import Cost


def ray_steps(points: np.ndarray, origin: np.ndarray, res: float) -> int:
    """Voxel steps the DDA takes for a scan: the L1 distance in voxels from origin to end point."""
    d = np.abs(np.floor(np.asarray(points, np.float64) / res) - np.floor(np.asarray(origin, np.float64) / res))
    return int(d.sum())


def insertion_cost(n_rays: int, steps: int) -> Cost:
    """Per step: 3 compares to pick the axis, an add of tDelta (double), a key increment, a
    3-key compare with the end, a min of tMax and a compare with the length; per ray the set-up
    (norm, 3 divisions, 6 multiply-adds). Bytes: the points read (12 B a ray) and one key and
    flag written per step (8 B) before de-duplication."""
    return Cost(
        ops={"fadd": steps * 2 + n_rays * 9, "fmul": n_rays * 9, "int_cmp": steps * 8, "int_add": steps},
        bytes_min=12 * n_rays + 8 * steps,
    )
