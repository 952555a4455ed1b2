import cv2
import numpy as np
import pytest

from fiducial_nav.camera import Camera


@pytest.fixture
def cam(rng):
    d = (rng.uniform(-0.3, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-2e-3, 2e-3), rng.uniform(-2e-3, 2e-3),
         rng.uniform(-0.02, 0.02))
    return Camera(600 + rng.uniform(-50, 50), 600 + rng.uniform(-50, 50), 320 + rng.uniform(-9, 9),
                  240 + rng.uniform(-9, 9), 640, 480, d)


def test_project_matches_opencv(cam, rng):
    pts = rng.uniform([-1, -0.8, 1.0], [1, 0.8, 4.0], (500, 3))
    rvec, tvec = rng.normal(0, 0.2, 3), rng.normal(0, 0.1, 3)
    want = cv2.projectPoints(pts, rvec, tvec, cam.K, cam.dist_array)[0].reshape(-1, 2)
    got = cam.project(pts, cv2.Rodrigues(rvec)[0], tvec)
    assert np.abs(got - want).max() < 1e-9


def test_undistort_matches_opencv_and_inverts_project(cam, rng):
    n = rng.uniform([-0.5, -0.4], [0.5, 0.4], (500, 2))
    px = cam.project(np.concatenate([n, np.ones((500, 1))], axis=1))
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
    want = cv2.undistortPoints(px.reshape(-1, 1, 2), cam.K, cam.dist_array, criteria=crit).reshape(-1, 2)
    got = cam.undistort(px)
    assert np.abs((got - want) * cam.fx).max() < 1e-9  # in pixels
    assert np.abs(got - n).max() * cam.fx < 1e-9
    five = cv2.undistortPoints(px.reshape(-1, 1, 2), cam.K, cam.dist_array).reshape(-1, 2)
    assert np.abs(cam.undistort(px, iterations=5) - five).max() * cam.fx < 1e-9  # OpenCV's default: 5 steps


def test_undistort_of_a_few_points_is_the_vector_iteration_bit_for_bit(cam, rng):
    """Up to SCALAR_POINTS points run the iteration on Python floats: same bits as numpy's."""
    from fiducial_nav.camera import SCALAR_POINTS

    for n in (1, 4, SCALAR_POINTS):
        px = rng.uniform([0, 0], [640, 480], (n, 2))
        for it, eps in ((100, 1e-15), (5, 1e-15), (3, 0.0)):
            got = cam.undistort(px, iterations=it, eps=eps)
            assert np.array_equal(got, cam._undistort_vector(px, it, eps)), (n, it)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
        want = cv2.undistortPoints(px.reshape(-1, 1, 2), cam.K, cam.dist_array, criteria=crit).reshape(-1, 2)
        assert np.abs((cam.undistort(px) - want) * cam.fx).max() < 1e-9


def test_rays_round_trip(cam, rng):
    px = rng.uniform([20, 20], [620, 460], (200, 2))
    rays = cam.pixel_to_ray(px)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0)
    assert np.abs(cam.ray_to_pixel(rays) - px).max() < 1e-8


def test_yaml_round_trip_is_opencv_readable(tmp_path, cam):
    cam.save(tmp_path / "cam.yaml")
    back = Camera.load(tmp_path / "cam.yaml")
    assert back == cam
    fs = cv2.FileStorage(str(tmp_path / "cam.yaml"), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), cam.K)
    fs.release()


@pytest.mark.parametrize("make, err, match", [
    (lambda: Camera(0, 600, 320, 240, 640, 480), ValueError, "focal lengths must be positive"),
    (lambda: Camera(600, 600, float("nan"), 240, 640, 480), ValueError, "cx must be a finite"),
    (lambda: Camera(600, 600, 320, 240, 0, 480), ValueError, "width must be a positive"),
    (lambda: Camera(600, 600, 320, 240, 640, 480, (0, 0, 0)), ValueError, "dist must be 5"),
    (lambda: Camera(600, 600, 320, 240, 640, 480).project(np.zeros((3, 2))), ValueError, r"shape \(N, 3\)"),
    (lambda: Camera(600, 600, 320, 240, 640, 480).project([[0, 0, -1.0]]), ValueError, "behind"),
    (lambda: Camera(600, 600, 320, 240, 640, 480).undistort([[np.nan, 1]]), ValueError, "finite"),
    (lambda: Camera(600, 600, 320, 240, 640, 480).undistort(np.array([["a", "b"]])), TypeError, "numeric"),
    (lambda: Camera.from_matrix(np.eye(2)), ValueError, "3x3"),
    (lambda: Camera.load("/nonexistent.yaml"), FileNotFoundError, "camera file not found"),
])
def test_bad_input(make, err, match):
    with pytest.raises(err, match=match):
        make()
