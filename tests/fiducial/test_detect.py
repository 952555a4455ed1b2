"""Detection of the CCC target: coverage, centre accuracy, no false positives on real images,
explicit statuses for bad frames."""

import numpy as np
import pytest

from conftest import view
from fiducial_nav.detect import DetectParams, detect
from fiducial_nav.pose import estimate_pose, outline_centroids
from fiducial_nav.render import Imaging, render_plane, render_target
from hpec.stereo.data import data_dir

NOISY = Imaging(blur=1.0, noise=2.0)


@pytest.mark.parametrize("distance, angles", [(0.3, (0, 30)), (0.6, (0, 30, 60)), (1.0, (0, 30, 45, 60)),
                                              (2.0, (0, 30, 45, 60)), (2.5, (0, 30, 45)), (3.0, (0, 30))])
def test_detects_over_range_and_angle(goggles_cam, ccc, rng, distance, angles):
    for ang in angles:
        for sign in (-1, 1):
            R, t = view(distance, sign * ang, lateral=rng.uniform(-0.03, 0.03))
            d = detect(render_target(goggles_cam, ccc, R, t, imaging=NOISY, rng=rng), ccc)
            assert d.ok, f"{distance} m, {sign * ang} deg: {d.status} ({d.message})"
            truth = outline_centroids(goggles_cam, ccc, R, t)
            assert np.abs(d.centres - truth).max() < 0.3


def test_centre_error_at_one_metre(goggles_cam, ccc, rng):
    """Bias-corrected centres (the marker centres' images) against the truth, RMS, at 1 m."""
    errs = []
    for _ in range(20):
        R, t = view(1.0, rng.uniform(-45, 45), lateral=rng.uniform(-0.1, 0.1))
        d = detect(render_target(goggles_cam, ccc, R, t, imaging=NOISY, rng=rng), ccc)
        assert d.ok
        p = estimate_pose(d.centres, goggles_cam, ccc)
        corrected = d.centres - (outline_centroids(goggles_cam, ccc, p.R, p.t) - goggles_cam.project(ccc.points, p.R, p.t))
        errs.append(corrected - goggles_cam.project(ccc.points, R, t))
    rms = float(np.sqrt(np.mean(np.sum(np.concatenate(errs) ** 2, axis=1))))
    assert rms < 0.05, rms


def _real_images():
    import skimage.data as sd

    out = [("skimage." + n, getattr(sd, n)()) for n in ("camera", "coins", "moon", "text", "page", "brick", "grass",
                                                          "gravel", "checkerboard", "astronaut", "coffee", "rocket")]
    mav0 = data_dir() / "euroc_v1_01" / "mav0"
    import cv2

    for cam in ("cam0", "cam1"):
        for f in sorted((mav0 / cam / "data").glob("*.png")):
            out.append((f"euroc.{cam}.{f.name}", cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)))
    return out


def test_no_false_detections_on_real_images():
    imgs = _real_images()
    assert len(imgs) >= 12
    for thr in ("adaptive", "otsu"):
        hits = [name for name, img in imgs if detect(img, params=DetectParams(threshold=thr)).ok]
        assert not hits, f"{thr}: false detections in {hits}"


def test_statuses_of_bad_frames(goggles_cam, ccc, rng):
    R, t = view(1.0, 10)
    assert detect(np.zeros((480, 640), np.uint8), ccc).status == "no_target"
    assert detect(np.full((480, 640), 255, np.uint8), ccc).status == "no_target"
    # three of four markers: paint over marker 2
    m2 = ccc.markers[2]

    def three(x, y):
        a = ccc.albedo(x, y)
        return np.where((x - m2.x) ** 2 + (y - m2.y) ** 2 < (1.2 * m2.outer_radius) ** 2, 1.0, a)

    img = render_plane(goggles_cam, three, (ccc.plate_x, ccc.plate_y), R, t, imaging=NOISY, rng=rng)
    d = detect(img, ccc)
    assert d.status == "partial", d.message
    truth = np.delete(goggles_cam.project(ccc.points, R, t), 2, axis=0)
    near = [min(np.hypot(*(c.centre - p)) for c in d.candidates) for p in truth]
    assert max(near) < 1.0  # the three markers left are among the candidates
    # two targets side by side: two consistent sets
    R1, t1 = view(1.5, 0)
    left = render_target(goggles_cam, ccc, R1, t1 + [-0.16, 0, 0], imaging=Imaging())
    both = render_target(goggles_cam, ccc, R1, t1 + [0.16, 0, 0], background=left, imaging=Imaging())
    assert detect(both, ccc).status == "ambiguous"
    # colour input works like grey
    col = np.repeat(render_target(goggles_cam, ccc, R, t)[:, :, None], 3, axis=2)
    assert detect(col, ccc).ok


@pytest.mark.parametrize("img, err, match", [
    (np.zeros((480, 640), np.float32), TypeError, "uint8"),
    (np.zeros((480, 640, 2), np.uint8), ValueError, "grey or"),
    (np.zeros((4, 4), np.uint8), ValueError, "too small"),
])
def test_bad_images(img, err, match):
    with pytest.raises(err, match=match):
        detect(img)


def test_bad_params():
    with pytest.raises(ValueError, match="threshold must be"):
        DetectParams(threshold="mean")
    with pytest.raises(ValueError, match="odd window"):
        DetectParams(block=10)


def test_detection_is_the_same_on_every_backend(target, goggles_cam, ccc, rng):
    """Threshold and labelling on the backend's kernels, the rest shared: the same candidates
    and the same centres as with OpenCV's passes, on a target view, a partial view and a real
    frame without the target."""
    import skimage.data as sd

    imgs = []
    for dist, ang in ((1.0, 20), (2.5, -40)):
        R, t = view(dist, ang)
        imgs.append(render_target(goggles_cam, ccc, R, t, imaging=NOISY, rng=rng))
    imgs.append(sd.camera())
    for thr in ("adaptive", "otsu"):
        p = DetectParams(threshold=thr)
        for img in imgs:
            a = detect(img, ccc, p)
            b = detect(img, ccc, p, backend=target.backend, device=target.device)
            assert a.status == b.status, (thr, a.message, b.message)
            key = lambda c: (round(c.centre[0], 9), round(c.centre[1], 9), c.ring_area, c.hole_area)  # noqa: E731
            assert sorted(map(key, a.candidates)) == sorted(map(key, b.candidates))
            if a.ok:
                np.testing.assert_allclose(b.centres, a.centres, rtol=0, atol=1e-9)


def test_whole_window_light_labelling_finds_the_same(goggles_cam, ccc, rng, monkeypatch):
    """numpy labels the light regions of a small image (a tracker's window) once instead of one
    crop a ring: the same candidates and centres, bit for bit, as the per-ring crops."""
    from fiducial_nav import detect as D

    R, t = view(1.0, 20)
    img = render_target(goggles_cam, ccc, R, t, imaging=NOISY, rng=rng)
    full = detect(img, ccc)
    assert full.ok
    (x0, y0), (x1, y1) = (full.centres.min(axis=0) - 60).astype(int), (full.centres.max(axis=0) + 60).astype(int)
    roi = (x0, y0, x1, y1)
    assert (x1 - x0) * (y1 - y0) <= D.WHOLE_LIGHT_PIXELS
    whole = detect(img, ccc, roi=roi)
    monkeypatch.setattr(D, "WHOLE_LIGHT_PIXELS", 0)
    crops = detect(img, ccc, roi=roi)
    assert whole.ok and crops.ok
    np.testing.assert_array_equal(whole.centres, crops.centres)
    key = lambda c: (c.centre[0], c.centre[1], c.ring_area, c.hole_area)  # noqa: E731
    assert sorted(map(key, whole.candidates)) == sorted(map(key, crops.candidates))


@pytest.mark.parametrize("threshold", ["adaptive", 110])
def test_marker_windows_compiled_agree_with_opencv(warp_target, goggles_cam, ccc, rng, threshold):
    """MarkerTracker on Warp (one kernel) against its OpenCV path: the same pairs, areas and boxes,
    centres to rounding; and both give the whole-frame detection's centres (their threshold is
    the frame's inside the windows), over the detection target's range and angles."""
    from fiducial_nav.detect import MarkerTracker
    from fiducial_nav.scenarios import random_view

    if warp_target.is_cuda:
        with pytest.raises(ValueError, match="CPU only"):
            MarkerTracker(ccc, backend="warp", device=warp_target.device)
        return
    params = DetectParams(threshold=threshold)
    ref, fast = MarkerTracker(ccc, params), MarkerTracker(ccc, params, backend="warp")
    seen = 0
    for _ in range(12):
        R, t = random_view(rng, distance=(0.3, 3.0), off_axis_deg=(-60, 60), camera=goggles_cam, target=ccc)
        img = render_target(goggles_cam, ccc, R, t, imaging=NOISY, rng=rng)
        prev = detect(img, ccc, params)
        if not prev.ok:
            continue
        moved = prev.centres + rng.uniform(-3, 3, 2)  # the windows off centre, as after motion
        a, b = ref.detect(img, prev, moved), fast.detect(img, prev, moved)
        assert (a.status, a.message) == (b.status, b.message)
        if not a.ok:
            continue
        seen += 1
        for ca, cb in zip(a.candidates, b.candidates):
            assert (ca.ring_area, ca.hole_area, ca.box) == (cb.ring_area, cb.hole_area, cb.box)
            np.testing.assert_allclose(cb.centre, ca.centre, rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.centres, a.centres, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.centres, prev.centres, rtol=0, atol=1e-9)
    assert seen >= 10, seen


def test_marker_windows_statuses_and_bad_input(goggles_cam, ccc, rng):
    from fiducial_nav.detect import MarkerTracker

    R, t = view(1.0, 20)
    img = render_target(goggles_cam, ccc, R, t, imaging=NOISY, rng=rng)
    prev = detect(img, ccc)
    mt = MarkerTracker(ccc)
    assert mt.detect(img, prev).ok
    assert mt.detect(np.full_like(img, 200), prev).status == "partial"  # blank frame: no marker in the windows
    shifted = np.roll(img, 60, axis=1)  # the target moved by more than the windows allow
    assert not mt.detect(shifted, prev).ok
    swapped = prev.centres[[1, 0, 2, 3]]  # windows' markers out of id order: not the target
    assert mt.detect(img, prev, swapped).status == "inconsistent"
    with pytest.raises(ValueError, match="'ok' Detection"):
        mt.detect(img, detect(np.full_like(img, 200), ccc))
    with pytest.raises(ValueError, match="4 finite pixel positions"):
        mt.detect(img, prev, np.full((4, 2), np.nan))
    with pytest.raises(ValueError, match="Otsu"):
        MarkerTracker(ccc, DetectParams(threshold="otsu"))
    with pytest.raises(ValueError, match="marker-window backend"):
        MarkerTracker(ccc, backend="taichi")
    with pytest.raises(ValueError, match="motion"):
        MarkerTracker(ccc, motion=float("nan"))
    with pytest.raises(TypeError, match="uint8"):
        mt.detect(img.astype(np.float32), prev)
