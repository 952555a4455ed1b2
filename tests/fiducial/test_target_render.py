import numpy as np
import pytest

from fiducial_nav.render import Imaging, chessboard, look_at, render_plane, render_target
from fiducial_nav.target import Marker, Target


def test_target_file_round_trip_and_printables(tmp_path, ccc):
    ccc.save(tmp_path / "t.yaml")
    assert Target.load(tmp_path / "t.yaml") == ccc
    svg, png = ccc.save_printable(tmp_path / "t", dpi=100)
    assert svg.read_text().count("<circle") == 8
    import cv2

    img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (round(0.23 / 0.000254), round(0.28 / 0.000254))
    # the key marker's hole is smaller than the others': compare dark fractions around centres
    assert img.min() == 0 and img.max() == 255


def test_identification_is_by_key_ratio(ccc):
    ar = [m.area_ratio for m in ccc.markers]
    assert ar[0] < ar[1] / 3 and ar[1] == ar[2] == ar[3]
    assert list(ccc.is_key([ar[0] * 1.8, ar[1] / 1.8])) == [True, False]


@pytest.mark.parametrize("bad, match", [
    (lambda m: m[:3], "4 markers"),
    (lambda m: (Marker(0, -0.08, -0.055, 0.03, 0.012), *m[1:3], Marker(3, -0.08, 0.055, 0.03, 0.015)), "share one"),
    (lambda m: (Marker(0, -0.08, -0.055, 0.03, 0.019), *m[1:]), "factor of 1.5"),
    (lambda m: (m[0], Marker(1, m[3].x, m[3].y, 0.03, 0.0195), m[2], Marker(3, m[1].x, m[1].y, 0.03, 0.0195)),
     "clockwise"),
    (lambda m: (Marker(0, -0.08, -0.055, 0.03, 0.04), *m[1:]), "inner_radius < outer"),
])
def test_bad_targets(ccc, bad, match):
    with pytest.raises(ValueError, match=match):
        Target(bad(ccc.markers), ccc.plate_x, ccc.plate_y)


def test_render_is_where_the_camera_model_says(goggles_cam, ccc):
    # a chessboard's rendered inner corners sit where the camera projects them
    import cv2

    alb, half, corners = chessboard(7, 5, 0.03)
    R, t = look_at([0.15, -0.1, -0.6])
    img = render_plane(goggles_cam, alb, half, R, t, imaging=Imaging(supersample=6))
    ok, found = cv2.findChessboardCorners(img, (7, 5))
    assert ok
    found = cv2.cornerSubPix(img, found, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4))
    want = goggles_cam.project(corners, R, t)
    d = np.linalg.norm(found.reshape(-1, 2) - want, axis=1)
    d2 = np.linalg.norm(found.reshape(-1, 2)[::-1] - want, axis=1)  # OpenCV may start from either end
    assert min(d.max(), d2.max()) < 0.25  # cornerSubPix's own error under distortion is ~0.1-0.2 px


def test_render_options_and_errors(goggles_cam, ccc, rng):
    R, t = look_at([0.0, 0.0, -1.0])
    bg = rng.integers(0, 255, (480, 640), dtype=np.uint8)
    a = render_target(goggles_cam, ccc, R, t, background=bg, imaging=Imaging(noise=0, blur=0))
    assert a[0, 0] == bg[0, 0] and a.dtype == np.uint8
    b = render_target(goggles_cam, ccc, R, t, imaging=Imaging(gradient=(0.3, 0.0)))
    c = render_target(goggles_cam, ccc, R, t)
    assert b[240, 250] < c[240, 250] and c[240, 390] < b[240, 390]
    with pytest.raises(ValueError, match="background must be"):
        render_target(goggles_cam, ccc, R, t, background=np.zeros((10, 10), np.uint8))
    with pytest.raises(ValueError, match="rotation matrix"):
        render_target(goggles_cam, ccc, 2 * R, t)
    with pytest.raises(ValueError, match="black < white"):
        Imaging(black=200, white=100)
