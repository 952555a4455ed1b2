from pathlib import Path

import numpy as np
import pytest

from hpec import stereo
from hpec.stereo import geometry as g
from hpec.stereo.data import data_dir

MAV0 = data_dir() / "euroc_v1_01" / "mav0"


@pytest.fixture(scope="module")
def calib():
    if not MAV0.is_dir():
        pytest.skip(f"no EuRoC data in {MAV0}")
    return g.load_euroc(MAV0)


def _first_pair():
    import cv2

    f = sorted((MAV0 / "cam0" / "data").glob("*.png"))[0]
    return cv2.imread(str(f), cv2.IMREAD_GRAYSCALE), cv2.imread(str(MAV0 / "cam1" / "data" / f.name), cv2.IMREAD_GRAYSCALE)


def test_euroc_calibration(calib):
    assert calib.image_size == (752, 480)
    assert calib.baseline == pytest.approx(0.110, abs=0.002)  # the VI-sensor's ~11 cm
    assert calib.K1[0, 0] == pytest.approx(458.654)
    # cam1 sits on the -x side of cam0's frame seen from cam1: T points along -x
    assert calib.T[0] < 0 and abs(calib.T[0]) > 0.99 * calib.baseline


def test_rectification_aligns_rows(calib):
    import cv2

    rect = g.Rectifier(calib)
    assert rect.baseline == pytest.approx(calib.baseline, rel=1e-6)

    def dy(a, b):
        orb = cv2.ORB_create(2000)
        k1, d1 = orb.detectAndCompute(a, None)
        k2, d2 = orb.detectAndCompute(b, None)
        m = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(d1, d2)
        return np.median([abs(k1[x.queryIdx].pt[1] - k2[x.trainIdx].pt[1]) for x in m])

    left, right = _first_pair()
    assert dy(left, right) > 5  # the raw pair is not row-aligned
    assert dy(*rect.rectify(left, right)) < 0.5


def test_euroc_disparity_to_cloud(calib):
    rect = g.Rectifier(calib)
    left, right = rect.rectify(*_first_pair())
    d = stereo.match(left, right, num_disparities=64)
    assert np.isfinite(d).mean() > 0.7
    pts, cols = g.points_from_disparity(d, rect.Q, image=left)
    assert pts.shape[0] == np.count_nonzero(d > 0) and cols.shape == pts.shape
    z = g.depth_from_disparity(d, rect.focal, rect.baseline)
    np.testing.assert_allclose(np.sort(pts[:, 2]), np.sort(z[d > 0]), rtol=1e-4)
    assert 0.5 < np.median(pts[:, 2]) < 10  # a room seen by a drone
    cloud = g.point_cloud(pts, cols)
    assert len(cloud.points) == pts.shape[0] and cloud.has_colors()


def test_points_of_a_constant_disparity_lie_on_a_plane():
    f, b, cx, cy = 500.0, 0.1, 40.0, 30.0
    Q = np.array([[1, 0, 0, -cx], [0, 1, 0, -cy], [0, 0, 0, f], [0, 0, 1 / b, 0]])
    d = np.full((60, 80), 10.0, np.float32)
    d[0, 0] = np.nan
    d[1, 1] = -1
    pts, _ = g.points_from_disparity(d, Q)
    assert pts.shape == (60 * 80 - 2, 3)
    np.testing.assert_allclose(pts[:, 2], f * b / 10.0, rtol=1e-6)
    z = g.depth_from_disparity(d, f, b)
    assert np.isnan(z[0, 0]) and np.isnan(z[1, 1]) and z[5, 5] == pytest.approx(5.0)


def test_bad_input(tmp_path, calib):
    with pytest.raises(FileNotFoundError, match="EuRoC calibration not found"):
        g.load_euroc(tmp_path)
    with pytest.raises(ValueError, match="must be an image of 752x480"):
        g.Rectifier(calib).rectify(np.zeros((10, 10), np.uint8), np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="alpha must be in"):
        g.Rectifier(calib, alpha=2)
    with pytest.raises(ValueError, match="R must be a rotation"):
        g.StereoCalibration(calib.K1, calib.D1, calib.K2, calib.D2, 2 * calib.R, calib.T, calib.image_size)
    with pytest.raises(ValueError, match="K1 must have shape"):
        g.StereoCalibration(np.eye(2), calib.D1, calib.K2, calib.D2, calib.R, calib.T, calib.image_size)
    with pytest.raises(ValueError, match="focal and baseline must be positive"):
        g.depth_from_disparity(np.ones((2, 2)), 0, 1)
    with pytest.raises(TypeError, match="disparity must be real"):
        g.depth_from_disparity(np.ones((2, 2), complex), 400, 0.1)
    with pytest.raises(TypeError, match="Q must be real"):
        g.points_from_disparity(np.ones((2, 2), np.float32), np.eye(4, dtype=complex))
    with pytest.raises(ValueError, match="max_depth must be None or a positive"):
        g.points_from_disparity(np.ones((2, 2), np.float32), np.eye(4), max_depth=float("nan"))
    with pytest.raises(TypeError, match="image must be a grey or colour"):
        g.points_from_disparity(np.ones((2, 2), np.float32), np.eye(4), image=np.zeros((2, 2), bool))
    with pytest.raises(ValueError, match=r"points must have shape \(N, 3\)"):
        g.point_cloud(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="colors must be"):
        g.point_cloud(np.zeros((4, 3)), np.full((4, 3), 2.0))
