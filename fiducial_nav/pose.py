"""Exterior orientation of the target from its four marker centres: Haralick's iterative method.

Given unit viewing rays ``v_i`` (from the undistorted image centres) and the markers' target
coordinates ``P_i``, alternate between

1. absolute orientation: the rotation and translation that best map ``P_i`` onto the points
   ``d_i v_i`` at the current depths (least squares, by SVD: Arun et al. 1987 with Umeyama's
   reflection fix, no scale), and
2. new depths ``d_i = v_iᵀ (R P_i + t)``: each transformed point projected onto its ray,

until the object-space error ``sum |(I - v_i v_iᵀ)(R P_i + t)|²`` stops falling (relative change
below ``tol``) or ``max_iterations`` pass (Haralick et al. 1989; Lu, Hager & Mjolsness 2000
prove the object-space iteration converges). A first frame starts from a from the plane-to-image homography (:func:`homography_pose`); later frames start from
the previous pose.

A planar target seen from far off has two poses that explain the image almost equally well
(the target tilted towards or away from the line of sight). :func:`estimate_pose` also runs
the iteration from the mirror of the solution's tilt about the line of sight and reports that
second minimum, with its error, so a caller (the MEKF) can tell an ambiguous frame.

The image centroid of a ring is not the image of its centre: perspective and lens distortion
shift it towards the side nearer the camera or the image edge (0.1-1 px here). With
``correct_bias`` the detected centroids are corrected by the shift the first pose predicts
(each ring's imaged area centroid, :func:`outline_centroids`, minus the projection of its
centre) and the pose re-estimated from there.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from fiducial_nav.camera import Camera
from fiducial_nav.so3 import exp_so3
from fiducial_nav.target import _succ
from hpec.kernels._checks import real_array


def absolute_orientation(P, Q) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) minimising sum |R P_i + t - Q_i|² over rotations (det R = +1), for (N, 3) arrays, N >= 3."""
    P, Q = real_array("P", P), real_array("Q", Q)
    if P.shape != Q.shape or P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 3:
        raise ValueError(f"P and Q must both be (N, 3) with N >= 3, got {P.shape} and {Q.shape}")
    if not (np.isfinite(P).all() and np.isfinite(Q).all()):
        raise ValueError("P and Q must be finite")
    for name, X in (("P", P), ("Q", Q)):
        sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
        if sv[1] <= 1e-12 * max(sv[0], 1e-300):
            raise ValueError(f"{name}'s points are coincident or collinear: the rotation is not determined")
    return _absolute_orientation(P, Q)


def _absolute_orientation(P, Q):
    """:func:`absolute_orientation` on checked float64 arrays (the iteration's inner call)."""
    pc, qc = P.mean(axis=0), Q.mean(axis=0)
    U, _, Vt = np.linalg.svd((Q - qc).T @ (P - pc))
    R = U @ Vt
    if np.linalg.det(R) < 0:  # Umeyama's reflection fix: flip the least singular direction
        R = U @ (Vt * _FLIP_LAST)
    return R, qc - R @ pc


_FLIP_LAST = np.array([[1.0], [1.0], [-1.0]])


@dataclass
class PoseResult:
    """Target-to-camera pose (X_cam = R X + t) and how it was found."""

    R: np.ndarray
    t: np.ndarray
    error: float  # object-space error, m² (sum over markers)
    reprojection_px: float  # RMS image distance of the projected centres from the (corrected) centres
    iterations: int
    converged: bool
    alternative: "PoseResult | None" = None  # the second planar minimum, when found and distinct

    @property
    def ambiguity(self) -> float:
        """Image-space error of the second minimum over this one's (inf when none was found):
        near 1, the two poses explain the image about equally well."""
        if self.alternative is None:
            return float("inf")
        return self.alternative.reprojection_px / max(self.reprojection_px, 1e-12)


def _object_error(v, P, R, t) -> float:
    X = P @ R.T + t
    perp = X - v * np.sum(X * v, axis=1, keepdims=True)
    return float(np.sum(perp * perp))


def haralick(rays, points, R0=None, t0=None, *, max_iterations: int = 50, tol: float = 1e-12):
    """(R, t, error, iterations, converged) by the iteration in the module docstring."""
    v = real_array("rays", rays)
    P = real_array("points", points)
    if v.shape != P.shape or v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3:
        raise ValueError(f"rays and points must both be (N, 3) with N >= 3, got {v.shape} and {P.shape}")
    if not (np.isfinite(v).all() and np.isfinite(P).all()):
        raise ValueError("rays and points must be finite")
    norms = np.linalg.norm(v, axis=1, keepdims=True)
    if not (norms > 0).all():
        raise ValueError(f"rays must be non-zero directions, got {int((norms == 0).sum())} zero ray(s)")
    v = v / norms
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
        raise ValueError(f"max_iterations must be a positive integer, got {max_iterations!r}")
    if R0 is None and np.ptp(P[:, 2]) < 1e-12 and v.shape[0] >= 4:
        R0, t0 = homography_pose(v, P)
    if R0 is not None:
        d = np.sum((P @ np.asarray(R0, np.float64).T + np.asarray(t0, np.float64)) * v, axis=1)
        d = np.where(d > 0, d, np.abs(d).mean() + 1e-9)
    else:  # fronto-parallel guess: the depth at which the rays' spread matches the markers'
        i, j = np.triu_indices(P.shape[0], 1)
        ang = np.arccos(np.clip(np.sum(v[i] * v[j], axis=1), -1, 1))
        d = np.full(P.shape[0], np.linalg.norm(P[i] - P[j], axis=1).sum() / max(ang.sum(), 1e-12))
    prev, R, t = np.inf, np.eye(3), np.zeros(3)
    for k in range(1, max_iterations + 1):
        R, t = _absolute_orientation(P, v * d[:, None])
        d = np.maximum(np.sum((P @ R.T + t) * v, axis=1), 1e-9)
        err = _object_error(v, P, R, t)
        if err < 1e-30 or (k > 1 and prev - err <= tol * prev):
            return R, t, err, k, True
        prev = err
    return R, t, _object_error(v, P, R, t), max_iterations, False


def homography_pose(rays, points) -> tuple[np.ndarray, np.ndarray]:
    """A first pose of a planar target (z = 0) from >= 4 rays: the plane-to-image homography by
    DLT, split into rotation columns and translation, the rotation made orthonormal by SVD.
    It starts the iteration on a first frame (instead of a fronto-parallel guess, from which the
    object-space iteration converges slowly for a tilted target)."""
    v = np.asarray(rays, np.float64)
    n = v[:, :2] / v[:, 2:3]
    X, Y = points[:, 0], points[:, 1]
    z, o = np.zeros_like(X), np.ones_like(X)
    A = np.concatenate([np.stack([X, Y, o, z, z, z, -n[:, 0] * X, -n[:, 0] * Y, -n[:, 0]], 1),
                        np.stack([z, z, z, X, Y, o, -n[:, 1] * X, -n[:, 1] * Y, -n[:, 1]], 1)])
    H = np.linalg.svd(A)[2][-1].reshape(3, 3)
    lam = 2.0 / (np.linalg.norm(H[:, 0]) + np.linalg.norm(H[:, 1]))
    if (lam * H[:, 2])[2] < 0:
        lam = -lam
    r1, r2, t = lam * H[:, 0], lam * H[:, 1], lam * H[:, 2]
    U, _, Vt = np.linalg.svd(np.stack([r1, r2, np.cross(r1, r2)], 1))
    R = U @ np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    return R, t


def refine(n, P, R, t, iterations: int = 5):
    """Gauss-Newton on sum |pi(R P_i + t) - n_i|² (n: (N, 2) normalised image points),
    rotation updated on the left by exp of a rotation vector. Returns (R, t, steps).

    The Jacobian's rows are ``[RP_i x a, a]`` for the two rows ``a`` of the projection's
    derivative (d/dw of ``a . (exp(w) RP_i)`` is ``RP_i x a``); each step solves the 6x6 normal
    equations (a least-squares solver gave the same steps to ~1e-15 at four times the cost)."""
    N = P.shape[0]
    J = np.empty((2 * N, 6))
    for k in range(1, iterations + 1):
        RP = P @ R.T
        X = RP + t
        z = X[:, 2]
        if np.any(z <= 1e-9):
            return R, t, k - 1
        iz = 1 / z
        u, v = X[:, 0] * iz, X[:, 1] * iz
        r = np.empty(2 * N)
        r[0::2], r[1::2] = u - n[:, 0], v - n[:, 1]
        a, b, c = RP[:, 0], RP[:, 1], RP[:, 2]
        # rows for u: a_u = (1, 0, -u) / z;  for v: a_v = (0, 1, -v) / z
        J[0::2, 0], J[0::2, 1], J[0::2, 2] = -b * u * iz, (c + a * u) * iz, -b * iz
        J[1::2, 0], J[1::2, 1], J[1::2, 2] = -(c + b * v) * iz, a * v * iz, a * iz
        J[0::2, 3], J[0::2, 4], J[0::2, 5] = iz, 0.0, -u * iz
        J[1::2, 3], J[1::2, 4], J[1::2, 5] = 0.0, iz, -v * iz
        try:
            step = np.linalg.solve(J.T @ J, -(J.T @ r))
        except np.linalg.LinAlgError:  # degenerate geometry: the least-squares step
            step = np.linalg.lstsq(J, -r, rcond=None)[0]
        R, t = exp_so3(step[:3]) @ R, t + step[3:]
        if np.abs(step).max() < 1e-12:
            return R, t, k
    return R, t, iterations


def _mirror_start(P, R, t):
    """The pose whose tilt about the line of sight to the target's centre mirrors (R, t)'s."""
    pc = P.mean(axis=0)
    c = R @ pc + t
    c = c / np.linalg.norm(c)
    n = R[:, 2]
    axis = np.cross(n, c)
    s = np.linalg.norm(axis)
    if s < 1e-9:  # seen straight on: no distinct mirror
        return None
    axis /= s
    ang = 2 * np.arctan2(s, np.dot(n, c))  # rotating n by twice its angle to c reflects it about c
    rot = exp_so3(axis * ang)
    R2 = rot @ R
    return R2, R @ pc + t - R2 @ pc


def _polygon_moments(p):
    """(area, centroid) of polygons ``p`` (..., S, 2), vertices in order."""
    x, y = p[..., 0], p[..., 1]
    xn, yn = _succ(x, -1), _succ(y, -1)
    cr = x * yn - xn * y
    A = cr.sum(axis=-1) / 2
    c = np.stack([((x + xn) * cr).sum(axis=-1), ((y + yn) * cr).sum(axis=-1)], axis=-1) / (6 * A[..., None])
    return A, c


@functools.lru_cache(maxsize=16)
def _outlines(target, samples: int) -> np.ndarray:
    """The markers' outer and inner circles as (4 * 2 * samples, 3) target-frame points (read-only,
    cached: a tracker asks for the same target every frame)."""
    a = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    m = target.markers
    cx = np.array([[mk.x, mk.x] for mk in m])[..., None]  # (4, 2 circles, 1)
    cy = np.array([[mk.y, mk.y] for mk in m])[..., None]
    r = np.array([[mk.outer_radius, mk.inner_radius] for mk in m])[..., None]
    pts = np.stack([cx + r * np.cos(a), cy + r * np.sin(a), np.zeros((4, 2, samples))], axis=-1).reshape(-1, 3)
    pts.flags.writeable = False
    return pts


def outline_centroids(camera: Camera, target, R, t, samples: int = 64) -> np.ndarray:
    """(4, 2) pixel area centroids of the markers' rings (annuli) as imaged: each circle's
    outline traced through the full camera model as a polygon of ``samples`` vertices, the
    ring's centroid ``(A_o c_o - A_i c_i) / (A_o - A_i)`` from the outer and inner outlines'
    moments. This is what :func:`fiducial_nav.detect.refine_centre` measures."""
    px = camera.project(_outlines(target, samples), R, t).reshape(4, 2, samples, 2)
    A, c = _polygon_moments(px)
    return (A[:, 0, None] * c[:, 0] - A[:, 1, None] * c[:, 1]) / (A[:, 0] - A[:, 1])[:, None]


def estimate_pose(centres, camera: Camera, target, *, warm: tuple | None = None, max_iterations: int = 10,
                  tol: float = 1e-6, refine_steps: int = 4, correct_bias: bool = True,
                  second_minimum: bool = True) -> PoseResult:
    """Pose of ``target`` from its detected marker centres (4, 2) pixels in id order.

    Args:
        warm: (R, t) of the previous frame to start from, or None. With ``correct_bias`` the
            centroid shift is then predicted from ``warm`` and the pose solved once.
        max_iterations, tol: the iteration's limits (per run).
        refine_steps: Gauss-Newton steps on the image-space error after the iteration (0: none).
        correct_bias: correct the centroids' perspective / distortion shift (module docstring),
            once, from the first pose.
        second_minimum: also look for the second planar minimum.
    """
    c = np.asarray(centres, np.float64)
    if c.shape != (4, 2) or not np.isfinite(c).all():
        raise ValueError(f"centres must be 4 finite pixel positions (4, 2), got shape {c.shape}")
    P = target.points

    def solve(meas, start):
        rays = camera.pixel_to_ray(meas)
        R, t, err, k, conv = haralick(rays, P, *start, max_iterations=max_iterations, tol=tol)
        if refine_steps:
            R, t, _ = refine(rays[:, :2] / rays[:, 2:3], P, R, t, refine_steps)
            err = _object_error(rays, P, R, t)
        return R, t, err, k, conv

    def bias(R, t):
        return outline_centroids(camera, target, R, t) - camera.project(P, R, t)

    if warm is not None and correct_bias:
        # tracking: the shift predicted by the previous frame's pose, one solve
        meas = c - bias(*warm)
        R, t, err, total, conv = solve(meas, warm)
    else:
        R, t, err, total, conv = solve(c, (None, None) if warm is None else warm)
        meas = c
        if correct_bias:
            meas = c - bias(R, t)
            R, t, err, k, conv = solve(meas, (R, t))
            total += k
    res = PoseResult(R, t, err, _reproj(camera, P, R, t, meas), total, conv)
    if second_minimum:
        start = _mirror_start(P, R, t)
        if start is not None:
            R2, t2, err2, k2, conv2 = solve(meas, start)
            if rotation_angle_deg(R2, R) > 0.5 and np.all((P @ R2.T + t2)[:, 2] > 0):
                alt = PoseResult(R2, t2, err2, _reproj(camera, P, R2, t2, meas), k2, conv2)
                if alt.reprojection_px < res.reprojection_px:
                    res, alt = alt, res
                res.alternative = alt
    return res


def _reproj(camera, P, R, t, meas) -> float:
    X = P @ R.T + t
    if np.any(X[:, 2] <= 0):
        return float("inf")
    return float(np.sqrt(np.mean(np.sum((camera.project(X) - meas) ** 2, axis=1))))


def rotation_angle_deg(Ra, Rb) -> float:
    """Angle of the rotation between two rotation matrices, degrees."""
    c = (np.trace(np.asarray(Ra).T @ np.asarray(Rb)) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


class TrackingPose:
    """The tracker's per-frame pose: :func:`estimate_pose` from the previous frame's pose
    (``warm``) with the bias correction and no search for the second minimum, for one camera and
    target.

    ``backend="numpy"`` calls :func:`estimate_pose`; ``backend="warp"`` runs the same steps as one
    compiled single-threaded kernel (:mod:`fiducial_nav._pose_warp`, CPU only: four points are no
    work for a GPU, whose launch and copy would cost more than the solve), the results equal to
    rounding (~1e-12). The one difference: where the Gauss-Newton normal equations are exactly
    singular (degenerate geometry) numpy takes a least-squares step and Warp raises ValueError.
    """

    BACKENDS = ("numpy", "warp")

    def __init__(self, camera: Camera, target, *, max_iterations: int = 2, tol: float = 1e-6, refine_steps: int = 4,
                 backend: str = "numpy", device: str = "cpu"):
        if backend not in self.BACKENDS:
            raise ValueError(f"pose backend must be one of {', '.join(self.BACKENDS)}, got {backend!r}")
        if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
            raise ValueError(f"max_iterations must be a positive integer, got {max_iterations!r}")
        if isinstance(refine_steps, bool) or not isinstance(refine_steps, int) or refine_steps < 0:
            raise ValueError(f"refine_steps must be a whole number >= 0, got {refine_steps!r}")
        if not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol >= 0):
            raise ValueError(f"tol must be a finite number >= 0, got {tol!r}")
        self.camera, self.target, self.backend = camera, target, backend
        self.max_iterations, self.tol, self.refine_steps = max_iterations, float(tol), refine_steps
        self._plan = None
        if backend == "warp":
            from hpec import backends

            rt = backends.get_runtime("warp", device)
            if rt.is_cuda:
                raise ValueError(f"the Warp tracking pose runs on the CPU only (one thread, four points), got device {device!r}")
            from fiducial_nav import _pose_warp

            cam = np.array([camera.fx, camera.fy, camera.cx, camera.cy, *camera.dist], np.float64)
            samples = 64
            self._plan = _pose_warp.TrackPosePlan(rt, cam, target.points, _outlines(target, samples), samples,
                                                  max_iterations, self.tol, refine_steps)
        elif device != "cpu":
            raise ValueError(f"numpy runs on the CPU only, got device {device!r}")

    def solve(self, centres, warm) -> PoseResult:
        """The pose from (4, 2) pixel centres in id order and the previous pose ``warm`` = (R, t)."""
        c = np.asarray(centres, np.float64)
        if c.shape != (4, 2) or not np.isfinite(c).all():
            raise ValueError(f"centres must be 4 finite pixel positions (4, 2), got shape {c.shape}")
        try:
            R0, t0 = (np.asarray(a, np.float64) for a in warm)
        except (TypeError, ValueError):
            raise ValueError("warm must be the previous pose (R 3x3, t 3)") from None
        if R0.shape != (3, 3) or t0.shape != (3,) or not (np.isfinite(R0).all() and np.isfinite(t0).all()):
            raise ValueError(f"warm must be a finite pose (R 3x3, t 3), got shapes {R0.shape} and {t0.shape}")
        if self._plan is None:
            return estimate_pose(c, self.camera, self.target, warm=(R0, t0), max_iterations=self.max_iterations,
                                 tol=self.tol, refine_steps=self.refine_steps, second_minimum=False)
        from fiducial_nav import _pose_warp as k

        out, _ = self._plan.solve(c, R0, t0)
        flag = out[k._FLAG]
        if flag == k.FLAG_BEHIND:
            raise ValueError("the warm pose puts the target behind or on the camera plane (z <= 0)")
        if flag != 0:
            raise ValueError("degenerate geometry: the Gauss-Newton normal equations are singular")
        return PoseResult(out[k._R:k._R + 9].reshape(3, 3).copy(), out[k._T:k._T + 3].copy(), float(out[k._ERR]),
                          float(out[k._REPROJ]), int(out[k._ITER]), bool(out[k._CONV]))
