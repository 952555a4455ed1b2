"""Scan-to-map localisation against an occupancy grid's distance field.

:class:`DistanceField` holds, for a box of the map, the Euclidean distance (metres) from each
voxel centre to the nearest occupied voxel centre (exact EDT on the grid, any backend of
:mod:`hpec.kernels.edt`) and its central-difference gradient, computed and kept on the backend's
device. :func:`register` finds the
camera-to-world pose ``T`` minimising ``sum rho(D(T p_i))`` over a frame's points ``p_i``
(camera frame), ``D`` the trilinearly interpolated field and ``rho`` Huber's loss, by
Levenberg-Marquardt on SE(3) (left perturbations ``T <- exp(xi) T``) from an initial guess (the
previous pose, or a constant-velocity prediction). Points outside the box carry no weight. A
result with fewer than ``min_inliers`` (60 %) of the points within the Huber threshold of the
map, or an inlier RMS above ``max_rms`` (one voxel), is ``diverged``: the caller should not
integrate that frame. (On 3DMatch, frames 1 and 2 against frame 0: 99 % inliers; frames 116 and
422, far from frame 0 and started from its pose: 9-35 %.)
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from hpec.kernels._checks import real_array


class DistanceField:
    """The field of a box of the map: ``shape`` (X, Y, Z) voxels, ``origin`` the world
    coordinates of voxel (0, 0, 0)'s centre. Held as the rows :func:`hpec.kernels.edt.field_rows`
    makes, on the backend and device that built it; ``distance`` (X, Y, Z) and ``gradient``
    (3, X, Y, Z) are host views, fetched on first use."""

    def __init__(self, origin, resolution: float, shape, rows, backend: str = "numpy", device: str = "cpu",
                 radius: int | None = None):
        self.radius = radius  # voxels: the transform's truncation (None: exact; see hpec.kernels.edt)
        self.origin = np.asarray(origin, np.float64)
        self.resolution = float(resolution)
        self.shape = tuple(int(v) for v in shape)
        self._buffers = {(backend, device): rows}
        self._host = rows if isinstance(rows, np.ndarray) else None

    @classmethod
    def from_points(cls, occupied_centres, resolution: float, *, pad: int = 10, backend: str = "numpy",
                    device: str = "cpu", radius: int | None = None) -> "DistanceField":
        """From the centres of occupied voxels (as ``OccupancyGrid.occupied_voxels()``);
        ``radius`` (voxels) truncates the transform (:mod:`hpec.kernels.edt`), None keeps it exact."""
        from hpec import backends
        from hpec.kernels.edt import field_rows

        c = np.asarray(occupied_centres, np.float64)
        if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] == 0:
            raise ValueError(f"occupied centres must be (M, 3) with M >= 1, got {c.shape}")
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ValueError(f"resolution must be a positive number of metres, got {resolution!r}")
        if not (isinstance(pad, int) and pad >= 1):
            raise ValueError(f"pad must be a positive number of voxels, got {pad!r}")
        k = np.floor(c / resolution).astype(np.int64)
        lo = k.min(axis=0) - pad
        shape = tuple(int(v) for v in k.max(axis=0) - lo + pad + 1)
        mask = np.zeros(shape, bool)
        idx = k - lo
        mask[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        rows = field_rows(mask, resolution, backend=backend, device=device, radius=radius)
        rt = backends.get_runtime(backend, device)
        return cls((lo + 0.5) * resolution, resolution, shape, rows, rt.backend, rt.device, radius)

    @classmethod
    def from_grid(cls, grid, *, pad: int = 10, radius: int | None = None,
                  reuse: "DistanceField | None" = None) -> "DistanceField | None":
        """From an :class:`hpec.ogrid.OccupancyGrid`'s occupied voxels, on the map's backend and
        device; None when nothing is occupied. A Taichi / Warp map (bounded or block-sparse) builds
        the mask (and its bounding box) on the device and never copies the map to the host;
        numpy's maps go through :meth:`from_points`. Both give the same field.

        ``reuse``: a field no longer needed (a SLAM loop's previous one) whose device rows this one
        takes over where they are big enough (rows are then allocated a quarter larger than needed,
        for the next frame's growth): creating a ~50 MB Taichi ndarray cost ~30 ms a frame on the
        2-core VM. When a field is made, ``reuse`` is emptied (whether or not its rows fitted) and
        using it afterwards raises; when none is (nothing occupied), ``reuse`` stays as it was."""
        if reuse is not None and not isinstance(reuse, DistanceField):
            raise TypeError(f"reuse must be a DistanceField or None, got {type(reuse).__name__}")
        if reuse is not None:
            reuse._live()  # an emptied field cannot be handed over twice
        if grid.backend == "numpy":
            occ = grid.occupied_voxels()
            if occ.shape[0] == 0:
                return None
            if reuse is not None:
                reuse._release()  # host rows: nothing to take over
            return cls.from_points(occ, grid.resolution, pad=pad, backend=grid.backend, device=grid.device,
                                   radius=radius)
        from hpec import backends
        from hpec.kernels.edt import field_rows_mask, new_rows

        got = grid.device_masks("occupied", pad)
        if got is None:
            return None
        key0, shape, mask = got
        rt = backends.get_runtime(grid.backend, grid.device)
        old = reuse._release() if reuse is not None else {}
        n, out = int(np.prod(shape)), old.get((rt.backend, rt.device))
        if reuse is not None and (out is None or out.shape[0] < n):
            out = new_rows(n + n // 4, backend=rt.backend, device=rt.device)
        rows = field_rows_mask(mask, shape, grid.resolution, backend=rt.backend, device=rt.device, radius=radius,
                               out=out)
        return cls((key0 + 0.5) * grid.resolution, grid.resolution, shape, rows, rt.backend, rt.device, radius)

    def _release(self) -> dict:
        """This field's buffers, handed over (see :meth:`from_grid`'s ``reuse``); it is empty after."""
        got, self._buffers, self._host = self._live(), None, None
        return got

    def rows(self) -> np.ndarray:
        """(X*Y*Z, 4) float64 rows [distance, gradient x, y, z] on the host."""
        if self._host is None:
            from hpec.kernels.edt import rows_to_numpy

            n = int(np.prod(self.shape))  # a reused buffer may hold more rows than the field
            self._host = rows_to_numpy(next(iter(self._live().values())))[:n]
        return self._host

    def _live(self) -> dict:
        if self._buffers is None:
            raise ValueError("this field's rows were handed to a newer field (reuse); it can no longer be used")
        return self._buffers

    @property
    def distance(self) -> np.ndarray:
        return self.rows().reshape(self.shape + (4,))[..., 0]

    @property
    def gradient(self) -> np.ndarray:
        return np.moveaxis(self.rows().reshape(self.shape + (4,))[..., 1:], -1, 0)

    def buffer(self, backend: str = "numpy", device: str = "cpu"):
        """The rows on (backend, device): the ones that built the field, or uploaded on first use."""
        from hpec import backends
        from hpec.kernels import register as rk

        rt = backends.get_runtime(backend, device)
        key = (rt.backend, rt.device)
        if key not in self._live():
            self._buffers[key] = rk.upload_field(self.rows(), backend=backend, device=device)
        return self._buffers[key]


# A point inside the cutoff samples the 8 nodes around it (distance within 1-Lipschitz reach:
# the cutoff + sqrt(3) voxels), whose gradients read their neighbours (one voxel more): a field
# truncated this many voxels past the cutoff (capped at radius + 1) gives those nodes their exact
# rows, so the localiser's sums equal the exact field's bit for bit. A point beyond the cutoff
# stays beyond it: where one of its nodes is capped, every node is past the cutoff + 1 voxel.
TRUNCATION_MARGIN = 3


def field_radius_for(cutoff: float, resolution: float) -> int:
    """The smallest truncation (voxels) that leaves the localiser's sums at ``cutoff`` (metres) exact."""
    return int(math.ceil(cutoff / resolution - 1e-9)) + TRUNCATION_MARGIN


@dataclass
class Registration:
    T: np.ndarray  # 4x4 camera-to-world
    status: str  # "converged", "max_iterations", "diverged"
    iterations: int
    rms: float  # RMS distance of the inliers, m
    inliers: float  # share of points inside the field and within the Huber threshold
    evaluations: int = 0  # normal equations evaluated (the first at T0 included)


def register(points, field: DistanceField, T0, *, huber: float | None = None, max_iterations: int = 30,
             tol: float = 1e-6, max_rms: float | None = None, min_inliers: float = 0.6, backend: str = "numpy",
             device: str = "cpu", on_device: bool | None = None) -> Registration:
    """See the module docstring; the sampling and normal equations run on ``backend``
    (:mod:`hpec.kernels.register`), and so does the whole search on Taichi and Warp when
    ``on_device`` is true (None: on CUDA; else the 6x6 solves run on the host between
    evaluations, as numpy's always do). ``points``: (N, 3) on the host, or a float64 (N, 3) array already on
    ``backend``'s device (a points plan's ``valid_points``, finite by construction: it is not
    read back to be checked)."""
    from hpec.kernels import register as rk

    on_dev_points = rk.on_device(points)
    rk.check_points_backend(points, backend)
    p = points if on_dev_points else real_array("points", points)
    shape = tuple(p.shape)
    if len(shape) != 2 or shape[1] != 3 or shape[0] < 6:
        raise ValueError(f"points must be (N, 3) with N >= 6, got {shape}")
    if not on_dev_points and not np.isfinite(p).all():
        raise ValueError("points must be finite")
    T = real_array("T0", T0).copy()
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"T0 must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not (np.allclose(R.T @ R, np.eye(3), atol=1e-5) and np.linalg.det(R) > 0
            and np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], rtol=0, atol=1e-9)):
        raise ValueError("T0 must be a rigid transform: an orthonormal rotation (det +1, to 1e-5) and a last row "
                         "0, 0, 0, 1")
    for name, v in (("huber", huber), ("max_rms", max_rms)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, numbers.Real) or not 0 < v < math.inf):
            raise ValueError(f"{name} must be None or a positive number of metres, got {v!r}")
    if isinstance(min_inliers, bool) or not isinstance(min_inliers, numbers.Real) or not 0 <= min_inliers <= 1:
        raise ValueError(f"min_inliers must be a share from 0 to 1, got {min_inliers!r}")
    rk.check_search(tol, max_iterations)
    if on_device not in (None, True, False):
        raise ValueError(f"on_device must be True, False or None, got {on_device!r}")
    delta = huber if huber is not None else 2 * field.resolution
    max_rms = max_rms if max_rms is not None else field.resolution
    cutoff = 3 * delta  # farther than this a point has no match in the map (ICP's correspondence distance)
    if field.radius is not None and field.radius < field_radius_for(cutoff, field.resolution):
        raise ValueError(f"the field is truncated at {field.radius} voxels; a cutoff of {cutoff:g} m (3 Huber widths) "
                         f"needs radius >= {field_radius_for(cutoff, field.resolution)}")
    kp = rk.plan(p, field.buffer(backend, device), field.shape, field.origin, field.resolution, delta, cutoff,
                 backend=backend, device=device)
    sol = kp.solve(T, tol, max_iterations, on_device=on_device)
    good, sd2 = int(round(sol.sums[28])), float(sol.sums[29])
    share = good / shape[0]
    rms = float(np.sqrt(sd2 / good)) if good else float("inf")
    status = "diverged" if share < min_inliers or rms > max_rms else sol.status
    return Registration(sol.T, status, sol.iterations, rms, share, sol.evaluations)
