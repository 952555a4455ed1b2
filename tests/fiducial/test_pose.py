"""Exterior orientation against OpenCV's planar solvers on identical detections."""

import cv2
import numpy as np
import pytest

from fiducial_nav.pose import absolute_orientation, estimate_pose, haralick, outline_centroids, rotation_angle_deg
from fiducial_nav.scenarios import random_view


def _ippe(cam, ccc, centres):
    ok, rv, tv = cv2.solvePnP(ccc.points, centres, cam.K, cam.dist, flags=cv2.SOLVEPNP_IPPE)
    assert ok
    return cv2.Rodrigues(rv)[0], tv.ravel()


def test_absolute_orientation_recovers_a_rotation_without_reflection(rng):
    P = rng.normal(size=(6, 3))
    from fiducial_nav.mekf import exp_so3

    R = exp_so3(rng.normal(size=3))
    t = rng.normal(size=3)
    R2, t2 = absolute_orientation(P, P @ R.T + t)
    assert np.allclose(R2, R, atol=1e-12) and np.allclose(t2, t, atol=1e-12)
    # coplanar points mirrored: the reflection fix still returns a proper rotation
    Q = P.copy()
    Q[:, 2] = 0
    R3, _ = absolute_orientation(Q, Q * [1, 1, -1])
    assert np.linalg.det(R3) > 0


def test_haralick_descends_and_estimate_pose_is_exact(goggles_cam, ccc, rng):
    """The object-space iteration never raises its error (Lu et al. 2000) but converges only
    linearly; estimate_pose (homography start, iteration, Gauss-Newton, bias correction) is
    near exact on exact centroids."""
    for _ in range(20):
        R, t = random_view(rng, camera=goggles_cam, target=ccc)
        X = ccc.points @ R.T + t
        rays = X / np.linalg.norm(X, axis=1, keepdims=True)
        R0 = R @ cv2.Rodrigues(np.array([0.05, -0.03, 0.02]))[0]
        errs = [haralick(rays, ccc.points, R0, t * 1.05, max_iterations=k, tol=0)[2] for k in (1, 2, 5, 20, 100)]
        assert all(b <= a * (1 + 1e-9) + 1e-18 for a, b in zip(errs, errs[1:])), errs
        p = estimate_pose(outline_centroids(goggles_cam, ccc, R, t), goggles_cam, ccc)
        # the bias correction is applied once, from the first pose: what is left is ~1e-3 deg, ~10 um
        assert rotation_angle_deg(R, p.R) < 0.01 and np.linalg.norm(p.t - t) < 5e-5


def test_pose_error_not_worse_than_ippe_over_1000_poses(goggles_cam, ccc, rng):
    """Detections as the detector delivers them (ring area centroids, 0.05 px noise); our pose
    (with the centroid-bias correction) against IPPE on the same detections."""
    ours, ippe = [], []
    for _ in range(1000):
        R, t = random_view(rng, camera=goggles_cam, target=ccc)
        c = outline_centroids(goggles_cam, ccc, R, t) + rng.normal(0, 0.05, (4, 2))
        p = estimate_pose(c, goggles_cam, ccc)
        Ri, ti = _ippe(goggles_cam, ccc, c)
        ours.append(np.linalg.norm(p.t - t))
        ippe.append(np.linalg.norm(ti - t))
    ours, ippe = np.array(ours), np.array(ippe)
    assert np.mean(ours) <= np.mean(ippe) and np.median(ours / ippe) <= 1.0, (np.mean(ours), np.mean(ippe))


def test_warm_start_and_bad_input(goggles_cam, ccc, rng):
    R, t = random_view(rng, camera=goggles_cam, target=ccc)
    c = outline_centroids(goggles_cam, ccc, R, t)
    cold = estimate_pose(c, goggles_cam, ccc)
    warm = estimate_pose(c, goggles_cam, ccc, warm=(cold.R, cold.t))
    assert warm.iterations <= cold.iterations and np.linalg.norm(warm.t - t) < 1e-4
    for bad in (c[:3], np.where(np.arange(8).reshape(4, 2) == 3, np.nan, c)):
        with pytest.raises(ValueError, match="4 finite pixel positions"):
            estimate_pose(bad, goggles_cam, ccc)


def test_tracking_pose_compiled_agrees_with_numpy(warp_target, goggles_cam, ccc, rng):
    """The Warp tracking pose gives numpy's (estimate_pose, warm, bias correction) to rounding,
    over random views with noisy centres and a warm start off by a frame's motion."""
    from fiducial_nav.pose import TrackingPose

    if warp_target.is_cuda:
        with pytest.raises(ValueError, match="CPU only"):
            TrackingPose(goggles_cam, ccc, backend="warp", device=warp_target.device)
        return
    ref = TrackingPose(goggles_cam, ccc)
    fast = TrackingPose(goggles_cam, ccc, backend="warp")
    for _ in range(200):
        R, t = random_view(rng, camera=goggles_cam, target=ccc)
        c = outline_centroids(goggles_cam, ccc, R, t) + rng.normal(0, 0.05, (4, 2))
        warm = (rotation_about(rng.normal(size=3), np.radians(rng.uniform(0, 2))) @ R, t + rng.normal(0, 0.005, 3))
        a, b = ref.solve(c, warm), fast.solve(c, warm)
        assert np.abs(a.R - b.R).max() < 1e-9 and np.abs(a.t - b.t).max() < 1e-9, (a.t, b.t)
        assert (a.iterations, a.converged) == (b.iterations, b.converged)
        assert b.error == pytest.approx(a.error, rel=1e-6, abs=1e-15)
        assert b.reprojection_px == pytest.approx(a.reprojection_px, rel=1e-6, abs=1e-9)
    # a warm pose behind the camera: an error, as numpy's projection raises one
    with pytest.raises(ValueError, match="behind"):
        fast.solve(c, (R, -t))
    with pytest.raises(ValueError, match="behind"):
        ref.solve(c, (R, -t))


def test_tracking_pose_bad_input(goggles_cam, ccc, rng):
    from fiducial_nav.pose import TrackingPose

    R, t = random_view(rng, camera=goggles_cam, target=ccc)
    c = outline_centroids(goggles_cam, ccc, R, t)
    tp = TrackingPose(goggles_cam, ccc)
    with pytest.raises(ValueError, match="4 finite pixel positions"):
        tp.solve(c[:3], (R, t))
    with pytest.raises(ValueError, match="finite pose"):
        tp.solve(c, (R[:2], t))
    with pytest.raises(ValueError, match="finite pose"):
        tp.solve(c, (R, np.array([np.nan, 0, 1.0])))
    with pytest.raises(ValueError, match="previous pose"):
        tp.solve(c, None)
    with pytest.raises(ValueError, match="pose backend"):
        TrackingPose(goggles_cam, ccc, backend="taichi")
    with pytest.raises(ValueError, match="max_iterations"):
        TrackingPose(goggles_cam, ccc, max_iterations=0)
    with pytest.raises(ValueError, match="CPU only"):
        TrackingPose(goggles_cam, ccc, device="cuda")


def rotation_about(axis, angle):
    from fiducial_nav.so3 import exp_so3

    a = np.asarray(axis, np.float64)
    return exp_so3(a / np.linalg.norm(a) * angle)


def test_absolute_orientation_and_haralick_bad_input(rng):
    P = rng.normal(size=(6, 3))
    with pytest.raises(ValueError, match="coincident or collinear"):
        absolute_orientation(np.zeros((5, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="coincident or collinear"):
        absolute_orientation(P, np.outer(np.arange(6.0), [1.0, 2.0, 3.0]))  # a line
    with pytest.raises(TypeError, match="P must be real"):
        absolute_orientation(P.astype(complex), P)
    absolute_orientation(P * [1, 1, 0], P * [1, 1, 0])  # coplanar (the planar target): fine
    rays = P + [0, 0, 5.0]
    with pytest.raises(ValueError, match="non-zero directions"):
        haralick(np.vstack([rays[:5], np.zeros(3)]), P)
    with pytest.raises(TypeError, match="rays must be real"):
        haralick(rays.astype(complex), P)
