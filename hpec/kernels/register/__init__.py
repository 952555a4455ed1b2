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
it to rounding, ~1e-12 relative).

``plan(...).solve(T0, tol, max_iterations)`` runs the whole Levenberg-Marquardt search of
:func:`hpec.slam.localise.register` (:func:`levenberg_marquardt`, the reference, on the host
between evaluations) and returns a :class:`Solution`. Taichi and Warp run it on the device
when ``on_device`` is true (None, the default: on CUDA, the host loop on a CPU): each round is one evaluation (the normal equations at the
candidate pose, summed on the device in a fixed order) and one single-thread update that takes or
refuses the step, adapts the damping and solves for the next step (6x6 Gaussian elimination with
partial pivoting), the state kept in a small float64 array (``STATE``); rounds are queued
``batch`` at a time and the state read back between batches (one synchronisation each, where the
host loop has one an evaluation), the rounds after the search ended returning at once. The same
decisions as the host loop; the device's solve rounds differently from LAPACK's, so the poses
agree to ~1e-12, not bit for bit (tests)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module

NTERMS, CHUNK = 30, 16
_IU = np.triu_indices(6)

# The device search's state, a float64 array: the accepted pose T, the candidate Tn (row-major
# 4x4), the sums at T (NTERMS), the step xi, the damping lam and its growth nu, the predicted
# decrease, the status (RUNNING, CONVERGED, MAX_ITERATIONS), the iteration (as the host loop
# counts it), evaluations so far, max_iterations, tol, and scratch for the 6x7 augmented system.
S_T, S_TN, S_SUMS, S_XI = 0, 16, 32, 62
S_LAM, S_NU, S_PRED, S_STATUS, S_IT, S_EVALS, S_MAXIT, S_TOL, S_A = 68, 69, 70, 71, 72, 73, 74, 75, 80
STATE = S_A + 42
RUNNING, CONVERGED, MAX_ITERATIONS = 0, 1, 2
STATUS = {CONVERGED: "converged", MAX_ITERATIONS: "max_iterations"}
LAM0 = 1e-3  # the initial damping
BATCH = 8  # rounds queued between read-backs of the device search (~ the median evaluations a frame)


@dataclass
class Solution:
    T: np.ndarray  # 4x4, the accepted pose
    status: str  # "converged" or "max_iterations"
    iterations: int  # as the host loop counts them (1 when the first step was already below tol)
    evaluations: int  # normal equations evaluated, the first at T0 included
    sums: np.ndarray  # the NTERMS sums at T


def initial_state(T0, tol: float, max_iterations: int) -> np.ndarray:
    """The device search's state before its first round (``STATE`` layout)."""
    st = np.zeros(STATE)
    T = np.asarray(T0, np.float64).ravel()
    st[S_T : S_T + 16] = T
    st[S_TN : S_TN + 16] = T  # the first round evaluates T0 itself
    st[S_LAM], st[S_NU], st[S_STATUS], st[S_IT] = LAM0, 2.0, RUNNING, 1
    st[S_MAXIT], st[S_TOL] = max_iterations, tol
    return st


def solution_from_state(st: np.ndarray) -> Solution:
    if st[S_STATUS] == RUNNING:
        raise RuntimeError("the device search has not finished")  # the plans loop until it has
    return Solution(st[S_T : S_T + 16].reshape(4, 4).copy(), STATUS[int(st[S_STATUS])], int(st[S_IT]),
                    int(st[S_EVALS]), st[S_SUMS : S_SUMS + NTERMS].copy())


def search_on_device_default(flag: bool | None, backend: str, device: str) -> bool:
    """``flag`` where given; None: the whole search on the device for Taichi (CPU and CUDA: its
    rounds run as a compute graph, and on the 2-core VM the device search took 6.2-8.1 ms on
    3DMatch frame 1 against the host loop's 9.3-13.8, 2026-12-22) and for Warp on CUDA; the host
    loop for numpy and Warp's CPU (one thread)."""
    if flag is not None:
        return bool(flag)
    return backend == "taichi" or backends.on_device_default(None, backend, device)


def check_search(tol, max_iterations, batch=BATCH):
    if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
        raise ValueError(f"tol must be a positive number (radians and metres), got {tol!r}")
    for name, v in (("max_iterations", max_iterations), ("batch", batch)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")


def _exp_se3(xi):
    from fiducial_nav.so3 import exp_so3

    T = np.eye(4)
    T[:3, :3] = exp_so3(xi[:3])
    T[:3, 3] = xi[3:]
    return T


def levenberg_marquardt(evaluate, T0, tol: float, max_iterations: int) -> Solution:
    """The search on the host, ``evaluate(T)`` giving the NTERMS sums at T: Levenberg-Marquardt
    with Nielsen's damping update (gain ratio of actual to predicted decrease); a step is taken
    only if it lowers the robust cost; the search stops when the step falls below ``tol``
    (radians and metres) before it is evaluated, or when no damping up to 1e8 gives a step that
    lowers the cost (both "converged"), or after ``max_iterations`` steps taken."""
    check_search(tol, max_iterations)
    T = np.array(T0, np.float64)
    sums = evaluate(T)
    evals = 1
    H, b, cost = unpack(sums)[:3]
    lam, nu, it, status = LAM0, 2.0, 0, "max_iterations"
    for it in range(1, max_iterations + 1):
        D = np.diag(np.diag(H) + 1e-12)  # the damping's scale: fixed while the step is retried
        while True:
            xi = -np.linalg.solve(H + lam * D, b)
            if np.abs(xi).max() < tol:
                status = "converged"
                break
            Tn = _exp_se3(xi) @ T
            sn = evaluate(Tn)
            evals += 1
            Hn, bn, cn = unpack(sn)[:3]
            predicted = -(b @ xi + 0.5 * xi @ H @ xi)
            if cn < cost and predicted > 0:
                rho = (cost - cn) / predicted
                lam, nu = lam * max(1 / 3, 1 - (2 * rho - 1) ** 3), 2.0
                break
            lam, nu = lam * nu, nu * 2
            if lam > 1e8:
                status = "converged"  # no step lowers the cost any more
                break
        if status == "converged":
            break
        T, sums, H, b, cost = Tn, sn, Hn, bn, cn
    return Solution(T, status, it, evals, np.asarray(sums, np.float64).copy())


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
    check_points_backend(points, backend)
    rt = backends.get_runtime(backend, device)
    p = points if on_device(points) else np.ascontiguousarray(points, np.float64)
    return backend_module(__name__, rt.backend).RegisterPlan(rt, p, field_buffer, tuple(int(v) for v in shape),
                                                             np.asarray(origin, np.float64), float(resolution),
                                                             float(delta), float(cutoff))


def _array_backend(a) -> str:
    return "numpy" if isinstance(a, np.ndarray) else type(a).__module__.split(".")[0]


def check_points_backend(points, backend: str) -> None:
    """Device points go with their own backend only: a ValueError naming it otherwise, raised
    before any backend is initialised (the other one need not be installed)."""
    backend = backends.check_backend(backend)
    if on_device(points) and _array_backend(points) != backend:
        raise ValueError(f"points on a {_array_backend(points)} device need that backend, not {backend}")


def on_device(points) -> bool:
    """Whether ``points`` is a Taichi or Warp device array (not a host array)."""
    return _array_backend(points) in ("taichi", "warp")


def unpack(out: np.ndarray):
    H = np.zeros((6, 6))
    H[_IU] = out[:21]
    H = H + np.triu(H, 1).T
    return H, out[21:27].copy(), float(out[27]), int(round(out[28])), float(out[29])
