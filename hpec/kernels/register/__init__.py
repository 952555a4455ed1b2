"""The localiser's inner kernel: for the points ``p_i`` under a pose ``T``, sample the map's
distance field (trilinear, distance and gradient packed as one row a voxel), weight each point
by Huber's loss (0 beyond ``cutoff`` or outside the field) and accumulate the Gauss-Newton
system ``H = sum w J^T J``, ``b = sum w J^T d`` (``J = [x x g, g]``), the robust cost, the count
of inliers (inside, ``d <= delta``) and the sum of their squared distances.

``plan(...).normal_equations(T)`` returns the ``NTERMS`` = 30 sums [H's upper triangle row by
row (21), b (6), cost, inliers, sum_d2]; :func:`unpack` gives (H (6, 6), b (6,), cost, inliers,
sum_d2). numpy is the reference; Taichi and Warp run one thread per ``CHUNK`` points, each
summing its points' terms in point order and writing one row, and the host sums the rows (no
atomics, so a run repeats bit for bit; numpy sums in another order, so the backends agree with
it to rounding, ~1e-12 relative)."""

from __future__ import annotations

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module

NTERMS, CHUNK = 30, 16
_IU = np.triu_indices(6)


def upload_field(packed, *, backend="numpy", device="cpu"):
    """The packed field (X*Y*Z, 4) float64 rows [distance, gradient x, y, z] on the backend's
    device, to reuse across plans (a 2 cm room is ~170 MB: upload it once per map)."""
    rt = backends.get_runtime(backend, device)
    return backend_module(__name__, rt.backend).upload_field(rt, np.ascontiguousarray(packed, np.float64))


def plan(points, field_buffer, shape, origin, resolution: float, delta: float, cutoff: float, *, backend="numpy",
         device="cpu"):
    """``points``: (N, 3) float64 on the host, or already on the plan's device (Taichi / Warp:
    a float64 (N, 3) array of that backend, as a points plan's ``valid_points`` returns);
    ``field_buffer``: from :func:`upload_field` on the same backend and device; ``shape``
    (X, Y, Z); ``origin``: world coordinates of voxel (0, 0, 0)'s centre."""
    rt = backends.get_runtime(backend, device)
    if on_device(points) and _array_backend(points) != rt.backend:
        raise ValueError(f"points on a {_array_backend(points)} device need that backend, not {rt.backend}")
    p = points if on_device(points) else np.ascontiguousarray(points, np.float64)
    return backend_module(__name__, rt.backend).RegisterPlan(rt, p, field_buffer, tuple(int(v) for v in shape),
                                                             np.asarray(origin, np.float64), float(resolution),
                                                             float(delta), float(cutoff))


def _array_backend(a) -> str:
    return "numpy" if isinstance(a, np.ndarray) else type(a).__module__.split(".")[0]


def on_device(points) -> bool:
    """Whether ``points`` is a Taichi or Warp device array (not a host array)."""
    return _array_backend(points) in ("taichi", "warp")


def unpack(out: np.ndarray):
    H = np.zeros((6, 6))
    H[_IU] = out[:21]
    H = H + np.triu(H, 1).T
    return H, out[21:27].copy(), float(out[27]), int(round(out[28])), float(out[29])
