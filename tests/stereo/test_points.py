"""hpec.kernels.points: 3D points of a fixed-point disparity, on every backend."""

import numpy as np
import pytest

from hpec import backends
from hpec.kernels import points as P
from hpec.stereo import SGMParams, disparity_from_fixed, match_plan
from hpec.stereo.geometry import points_from_disparity

Q = np.array([[1, 0, 0, -376.0], [0, 1, 0, -240.0], [0, 0, 0, 458.0], [0, 0, 1 / 0.11, 0]])
R = np.array([[0.8, -0.6, 0], [0.6, 0.8, 0], [0, 0, 1.0]])
T = np.array([1.0, -2.0, 0.5])


def _disp(rng, shape=(48, 75), min_d=0):
    return rng.integers((min_d - 1) * 16, (min_d + 64) * 16, shape).astype(np.int16)


@pytest.mark.parametrize("min_d", [0, 3])
def test_numpy_matches_opencv_reprojection(rng, min_d):
    """The reference equals cv2.reprojectImageTo3D's points (the host geometry path) pixel for
    pixel, the no-match code left out also when it is a positive disparity (min_d = 3: 32)."""
    d16 = _disp(rng, min_d=min_d)
    got = P.disparity_points(d16, Q, min_d=min_d, max_depth=5.0)
    want, _ = points_from_disparity(disparity_from_fixed(d16, min_d), Q, max_depth=5.0)
    ok = np.isfinite(got).all(axis=1)
    assert ok.sum() == want.shape[0] > 0
    np.testing.assert_allclose(got[ok], want, rtol=1e-6, atol=1e-6)
    assert not np.isfinite(got[(d16 == (min_d - 1) * 16).ravel()]).any()


def test_pose_and_limits(rng):
    d16 = _disp(rng)
    cam = P.disparity_points(d16, Q)
    world = P.disparity_points(d16, Q, R=R, t=T)
    ok = np.isfinite(cam).all(axis=1)
    np.testing.assert_array_equal(ok, np.isfinite(world).all(axis=1))
    np.testing.assert_allclose(world[ok], cam[ok] @ R.T + T, rtol=1e-5, atol=1e-5)
    near = P.disparity_points(d16, Q, max_depth=2.0)
    assert np.nanmax(near[:, 2]) <= 2.0 and np.isfinite(near).all(axis=1).sum() < ok.sum()


def test_backends_agree(accel_target, rng):
    d16 = _disp(rng, (61, 97), min_d=2)
    want = P.disparity_points(d16, Q, min_d=2, max_depth=4.0, R=R, t=T)
    got = P.disparity_points(d16, Q, min_d=2, max_depth=4.0, R=R, t=T, backend=accel_target.backend,
                             device=accel_target.device)
    assert got.dtype == np.float32 and got.shape == (61 * 97, 3)
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(want))
    ok = np.isfinite(want)
    np.testing.assert_allclose(got[ok], want[ok], rtol=2e-6, atol=1e-6)


def test_from_a_stereo_plan_on_the_device(target, rng):
    """A stereo plan's device disparity goes straight in (no copy through the host) and gives the
    points of its host read-back; then into the map as a device array."""
    left = rng.integers(0, 256, (40, 64)).astype(np.uint8)
    right = np.roll(left, -5, axis=1)
    sp = match_plan(left, right, num_disparities=16, params=SGMParams(), backend=target.backend, device=target.device)
    pp = P.plan(left.shape, Q, max_depth=50.0, backend=target.backend, device=target.device)
    pp.run(R, T, disp=sp.device_disparity())
    np.testing.assert_array_equal(pp.fetch(), P.disparity_points(sp.fetch(), Q, max_depth=50.0, R=R, t=T,
                                                                  backend=target.backend, device=target.device))
    if target.backend != "numpy":
        from hpec.ogrid import OccupancyGrid

        g = OccupancyGrid(0.5, backend=target.backend, device=target.device)
        rep = g.insert_point_cloud(pp.points, T)
        finite = int(np.isfinite(pp.fetch()).all(axis=1).sum())
        assert rep.non_finite == left.size - finite and rep.occupied_voxels > 0


def test_valid_points_are_the_host_compaction(target, rng):
    """valid_points(stride) on the device: the count and every stride-th finite row in pixel
    order, as float64, equal to compacting the fetched points on the host; a frame without a
    point gives 0 and an empty array; the stride is checked."""
    from hpec.kernels.points._numpy import valid_rows

    d16 = _disp(rng, (37, 53))
    d16[4] = -16  # a row without a point
    pp = P.plan(d16.shape, Q, max_depth=4.0, backend=target.backend, device=target.device)
    pp.upload(d16)
    pp.run(R, T)
    host = pp.fetch()
    for stride in (1, 2, 7):
        n, sub = pp.valid_points(stride)
        got = backends.to_host(sub)
        want_n, want = valid_rows(host, stride)
        assert n == want_n > 0 and got.dtype == np.float64 and np.array_equal(got, want), stride
    pp.upload(np.full(d16.shape, -16, np.int16))
    pp.run()
    n, sub = pp.valid_points(3)
    assert n == 0 and isinstance(sub, np.ndarray) and sub.shape == (0, 3)
    for bad, err in ((0, ValueError), (-1, ValueError), (1.5, TypeError), (True, TypeError)):
        with pytest.raises(err, match="stride"):
            pp.valid_points(bad)


def test_bad_input(target):
    d16 = np.zeros((4, 5), np.int16)
    with pytest.raises(TypeError, match="int16"):
        P.disparity_points(d16.astype(np.float32), Q)
    with pytest.raises(ValueError, match="non-empty"):
        P.disparity_points(np.zeros((0, 5), np.int16), Q)
    with pytest.raises(ValueError, match="finite 4x4"):
        P.disparity_points(d16, np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match="max_depth"):
        P.disparity_points(d16, Q, max_depth=0.0)
    with pytest.raises(ValueError, match="finite 3x3"):
        P.disparity_points(d16, Q, R=np.eye(4))
    with pytest.raises(ValueError, match="t must be 3"):
        P.disparity_points(d16, Q, t=[0, 0, np.inf])
    p = P.plan((4, 5), Q, backend=target.backend, device=target.device)
    with pytest.raises(ValueError, match=r"disparity must be"):
        p.run(disp=np.zeros((4, 6), np.int16))
