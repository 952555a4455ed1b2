"""Exact squared Euclidean distance transform of a 3-D occupancy mask, in voxels.

``squared_distance(occupied, backend=..., device=...)`` returns int64 (X, Y, Z): the squared
distance from each voxel to the nearest occupied voxel (0 on them). The numpy backend is
scipy's ``distance_transform_edt`` (the reference); Taichi and Warp run Felzenszwalb and
Huttenlocher's separable algorithm (the lower envelope of parabolas along x, then y, then z, one
thread per line, float64 intersections, integer results), so every backend returns the same
integers. A mask with no occupied voxel has no distances: an error.

``field_rows(occupied, resolution, backend=..., device=...)`` goes on to the localiser's field
on the same device, without a round trip through the host: one row a voxel (x-major, as
``reshape(-1, 4)`` of an (X, Y, Z, 4) array), [distance, d/dx, d/dy, d/dz] in float64 metres,
the distance ``sqrt(squared) * resolution`` and the gradient ``numpy.gradient``'s (central
differences inside, one-sided on the faces). It returns the backend's array (numpy, a Warp
array or a Taichi ndarray) for :func:`hpec.kernels.register.plan`; ``rows_to_numpy`` brings
one back.

``radius`` (an integer number of voxels, or None for the exact transform) truncates it: the
squared distance capped at ``(radius + 1)**2``, i.e. exact wherever it is below that cap and the
cap elsewhere (a voxel nearer than ``radius + 1`` has its nearest occupied voxel within ``radius``
along every axis, so a search of the ``(2 radius + 1)`` voxels around each voxel along x, then y,
then z, each pass capped, finds it exactly). Taichi and Warp run it a thread a voxel, ``2 radius
+ 1`` reads a pass and no serial walk along a line; numpy caps the exact transform. For the
localiser, whose points beyond its cutoff carry no weight, a field truncated a few voxels past
that cutoff gives the same sums as the exact one (see ``hpec.slam.localise.register``).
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


def check_radius(radius) -> int | None:
    if radius is None:
        return None
    if isinstance(radius, bool) or not isinstance(radius, (int, np.integer)) or not 1 <= radius <= 1 << 15:
        raise ValueError(f"radius must be None (exact) or a whole number of voxels from 1 to 32768, got {radius!r}")
    return int(radius)


def squared_distance(occupied, *, backend: str = "numpy", device: str = "cpu", radius: int | None = None) -> np.ndarray:
    m = check_mask(occupied)
    radius = check_radius(radius)
    rt = backends.get_runtime(backend, device)
    return backend_module(__name__, rt.backend).squared_distance(rt, m, radius)


def field_rows(occupied, resolution: float, *, backend: str = "numpy", device: str = "cpu", radius: int | None = None):
    m = check_mask(occupied)
    radius = check_radius(radius)
    if min(m.shape) < 2:
        raise ValueError(f"a field needs at least 2 voxels a side for its gradient, got {m.shape}")
    if not (resolution > 0 and np.isfinite(resolution)):
        raise ValueError(f"resolution must be a positive number of metres, got {resolution!r}")
    rt = backends.get_runtime(backend, device)
    return backend_module(__name__, rt.backend).field_rows(rt, m, float(resolution), radius)


def field_rows_mask(mask, shape, resolution: float, *, backend: str, device: str = "cpu", radius: int | None = None,
                    out=None):
    """:func:`field_rows` of an occupancy mask of ``shape`` already on a Taichi / Warp device
    (as ``BoxMap.occupied_mask`` makes it), with no trip through the host. ``out``: a float64
    rows buffer of that backend and device with at least X*Y*Z rows (from :func:`new_rows`) to
    write the rows into and return (the rows past X*Y*Z left as they are); None: a new one."""
    radius = check_radius(radius)
    shape = tuple(int(v) for v in shape)
    if len(shape) != 3 or min(shape) < 2 or max(shape) > 1 << 16:
        raise ValueError(f"a field needs 2 to 65536 voxels a side, got {shape}")
    if not (resolution > 0 and np.isfinite(resolution)):
        raise ValueError(f"resolution must be a positive number of metres, got {resolution!r}")
    rt = backends.get_runtime(backend, device)
    if rt.backend == "numpy":
        raise ValueError("field_rows_mask takes a device mask: use field_rows with numpy")
    mod = backend_module(__name__, rt.backend)
    n = int(np.prod(shape))
    if out is not None and not mod.rows_fit(rt, out, n):
        raise ValueError(f"out must be a float64 ({n} or more, 4) {rt.backend} array on {rt.device}, got "
                         f"{type(out).__name__} {tuple(getattr(out, 'shape', ()))}")
    return mod.field_rows_mask(rt, mask, shape, float(resolution), radius, out)


def new_rows(n: int, *, backend: str, device: str = "cpu"):
    """An uninitialised float64 (n, 4) rows buffer on a Taichi / Warp device, for
    :func:`field_rows_mask`'s ``out``."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive number of rows, got {n!r}")
    rt = backends.get_runtime(backend, device)
    if rt.backend == "numpy":
        raise ValueError("new_rows makes a device buffer: Taichi or Warp")
    return backend_module(__name__, rt.backend).new_rows(rt, int(n))


def within_mask(mask, shape, r2: int, *, backend: str, device: str = "cpu"):
    """A uint8 mask (the input's layout, on its Taichi / Warp device) of the voxels within
    squared distance ``r2`` (voxels², an integer >= 0) of an occupied voxel of ``mask`` (a
    device mask of ``shape`` as ``OccupancyGrid.device_masks`` gives it): the planner's
    inflation, ``squared_distance(m) <= r2``, without the int64 distances crossing to the host."""
    shape = tuple(int(v) for v in shape)
    if len(shape) != 3 or min(shape) < 1 or max(shape) > 1 << 16:
        raise ValueError(f"a mask needs 1 to 65536 voxels a side, got {shape}")
    if isinstance(r2, bool) or not isinstance(r2, (int, np.integer)) or r2 < 0:
        raise ValueError(f"r2 must be an integer >= 0 (squared voxels), got {r2!r}")
    rt = backends.get_runtime(backend, device)
    if rt.backend == "numpy":
        raise ValueError("within_mask takes a device mask: use squared_distance(m) <= r2 with numpy")
    return backend_module(__name__, rt.backend).within_mask(rt, mask, shape, int(r2))


def rows_to_numpy(rows) -> np.ndarray:
    """(X*Y*Z, 4) float64 on the host from what :func:`field_rows` returned."""
    return backends.to_host(rows)
