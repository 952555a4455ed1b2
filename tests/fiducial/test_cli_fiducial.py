"""fiducial-nav calibrate / track / simulate / target, and hpec bench fiducial."""

import csv
import json

import cv2
import numpy as np
import pytest

from fiducial_nav.calibrate import calibrate, parse_pattern
from fiducial_nav.cli import main
from fiducial_nav.render import Imaging, chessboard, look_at, render_plane, render_target


def _boards(cam, rng, n):
    alb, half, _ = chessboard(9, 6, 0.025)
    out = []
    for _ in range(n):
        d, a, b = rng.uniform(0.35, 0.55), np.radians(rng.uniform(-35, 35)), np.radians(rng.uniform(-25, 25))
        R, t = look_at(d * np.array([np.sin(a) * np.cos(b), np.sin(b), -np.cos(a) * np.cos(b)]),
                       [rng.uniform(-0.04, 0.04), rng.uniform(-0.03, 0.03), 0])
        r = np.radians(rng.uniform(-20, 20))
        Rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
        out.append(render_plane(cam, alb, half, Rz @ R, Rz @ t, imaging=Imaging(blur=0.7, noise=2.0, supersample=2),
                                rng=rng))
    return out


def test_calibrate_recovers_intrinsics_within_half_a_percent(goggles_cam, rng, tmp_path, capsys):
    imgs = _boards(goggles_cam, rng, 10) + [np.full((480, 640), 128, np.uint8)]  # one view without a board
    paths = []
    for i, im in enumerate(imgs):
        paths.append(str(tmp_path / f"b{i:02d}.png"))
        cv2.imwrite(paths[-1], im)
    out = tmp_path / "cam.yaml"
    assert main(["calibrate", *paths, "--pattern", "9x6", "--square", "0.025", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "rms reprojection error" in text and "pattern not found" in text and "b10.png" in text
    from fiducial_nav.camera import Camera

    k = Camera.load(out)
    for got, want in ((k.fx, goggles_cam.fx), (k.fy, goggles_cam.fy), (k.cx, goggles_cam.cx), (k.cy, goggles_cam.cy)):
        assert abs(got - want) / want < 0.005, (got, want)
    assert abs(k.dist[0] - goggles_cam.dist[0]) < 0.01


def test_calibrate_bad_input(goggles_cam, rng):
    with pytest.raises(ValueError, match="COLSxROWS"):
        parse_pattern("9by6")
    with pytest.raises(ValueError, match="square must be"):
        calibrate([np.zeros((480, 640), np.uint8)], (9, 6), -1)
    with pytest.raises(ValueError, match="found in 0 of 2"):
        calibrate([np.zeros((480, 640), np.uint8)] * 2, (9, 6), 0.025)
    with pytest.raises(ValueError, match="differs from the first"):
        calibrate([np.zeros((480, 640), np.uint8), np.zeros((240, 320), np.uint8)], (9, 6), 0.025)


def test_track_folder_writes_states(goggles_cam, ccc, rng, tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(12):
        R, t = look_at([0.1 + 0.01 * i, 0.05, -1.2])
        img = render_target(goggles_cam, ccc, R, t, imaging=Imaging(blur=1.0, noise=2.0, supersample=2), rng=rng)
        if i == 5:
            img = np.zeros_like(img)  # a black frame: no target, the filter predicts
        cv2.imwrite(str(folder / f"{i:04d}.png"), img)
    goggles_cam.save(tmp_path / "cam.yaml")
    out = tmp_path / "states.csv"
    assert main(["track", str(folder), "--camera", str(tmp_path / "cam.yaml"), "-o", str(out)]) == 0
    rows = list(csv.DictReader(open(out)))
    assert len(rows) == 12
    assert [r["status"] for r in rows].count("ok") == 11 and rows[5]["status"] == "no_target"
    assert rows[5]["filter"] == "no_measurement" and rows[0]["filter"] == "initialised"
    assert all(float(r["ms_frame"]) > 0 for r in rows)
    R, t = look_at([0.21, 0.05, -1.2])
    assert np.linalg.norm([float(rows[-1][f"p{a}"]) for a in "xyz"] - t) < 0.005
    assert float(rows[-1]["sigma_px"]) > 0
    # the compiled path (marker windows, pose, filter): the same states to rounding
    out2 = tmp_path / "states_warp.csv"
    assert main(["track", str(folder), "--camera", str(tmp_path / "cam.yaml"), "--compiled", "-o", str(out2)]) == 0
    rows2 = list(csv.DictReader(open(out2)))
    assert [r["status"] for r in rows2] == [r["status"] for r in rows]
    # the black frame: every search tried; the next one starts again from the whole frame
    assert [r["search"] for r in rows2] == ["full"] + ["markers"] * 4 + ["markers+roi+full", "full"] + ["markers"] * 5
    for a, b in zip(rows, rows2):  # marker windows threshold a smaller window: centres ~1e-3 px apart
        np.testing.assert_allclose([float(b[f"p{k}"]) for k in "xyz"], [float(a[f"p{k}"]) for k in "xyz"], atol=1e-4)


def test_track_bad_input(tmp_path, goggles_cam, capsys):
    goggles_cam.save(tmp_path / "cam.yaml")
    (tmp_path / "empty").mkdir()
    assert main(["track", str(tmp_path / "empty"), "--camera", str(tmp_path / "cam.yaml"), "-o", str(tmp_path / "s.csv")]) == 1
    assert "no images" in capsys.readouterr().err
    assert main(["track", str(tmp_path / "missing"), "--camera", str(tmp_path / "cam.yaml"), "-o", "x.csv"]) == 1
    assert "no such file" in capsys.readouterr().err


def test_simulate_writes_csv_and_plot(tmp_path):
    assert main(["simulate", "--scenario", "lateral", "--duration", "2", "-o", str(tmp_path)]) == 0
    rows = list(csv.DictReader(open(tmp_path / "track.csv")))
    assert len(rows) == 21 and all(r["status"] == "ok" for r in rows)
    assert max(float(r["meas_pos_err_m"]) for r in rows) < 0.005
    assert (tmp_path / "errors.png").stat().st_size > 1000


def test_target_printables(tmp_path):
    assert main(["target", "--dpi", "100", "-o", str(tmp_path / "t")]) == 0
    assert (tmp_path / "t.svg").read_text().startswith("<svg")
    assert cv2.imread(str(tmp_path / "t.png")) is not None and (tmp_path / "t.yaml").exists()


def test_bench_fiducial_rows(tmp_path):
    from hpec.cli import main as hpec_main

    out = tmp_path / "f.json"
    assert hpec_main(["bench", "fiducial", "--backend", "numpy", "--repeats", "2", "--min-time", "0",
                      "--warmup", "0", "--json", str(out)]) == 0
    rows = json.load(open(out))
    rows = rows["rows"] if isinstance(rows, dict) else rows
    impls = {r["impl"] for r in rows if r["metric"] == "ms_median"}
    assert impls == {"opencv_aruco", "detect", "pose", "pose_cold", "filter", "frame", "frame_full_search",
                     "threshold_ccl"}
    assert any(r["metric"] == "speedup_vs_opencv_aruco" and r["impl"] == "frame" for r in rows)
    with pytest.raises(SystemExit):
        hpec_main(["bench", "fiducial", "--pose-iterations", "0"])


def test_tracker_on_a_kernel_backend_matches_opencv(taichi_target, goggles_cam, ccc, rng):
    from fiducial_nav.track import Tracker

    imgs = [render_target(goggles_cam, ccc, *look_at([0.1 + 0.01 * i, 0.05, -1.2]),
                          imaging=Imaging(blur=1.0, noise=2.0, supersample=2), rng=rng) for i in range(4)]
    a, b = Tracker(goggles_cam, ccc), Tracker(goggles_cam, ccc, backend="taichi", device=taichi_target.device)
    for i, img in enumerate(imgs):
        ra, rb = a.step(img, 0.1 * i), b.step(img, 0.1 * i)
        assert (ra.status, ra.search) == (rb.status, rb.search)
        np.testing.assert_allclose(rb.pose[1], ra.pose[1], rtol=0, atol=1e-9)


def test_tracker_with_the_compiled_pose_matches_numpy(warp_target, goggles_cam, ccc, rng):
    from fiducial_nav.track import Tracker

    if warp_target.is_cuda:
        pytest.skip("the compiled tracking pose runs on the CPU only")
    imgs = [render_target(goggles_cam, ccc, *look_at([0.1 + 0.01 * i, 0.05, -1.2]),
                          imaging=Imaging(blur=1.0, noise=2.0, supersample=2), rng=rng) for i in range(4)]
    a, b = Tracker(goggles_cam, ccc), Tracker(goggles_cam, ccc, pose_backend="warp")
    for i, img in enumerate(imgs):
        ra, rb = a.step(img, 0.1 * i), b.step(img, 0.1 * i)
        assert (ra.status, ra.search, ra.filter_status) == (rb.status, rb.search, rb.filter_status)
        np.testing.assert_allclose(rb.pose[1], ra.pose[1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rb.pose[0], ra.pose[0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("backend", ["numpy", "warp"])
def test_tracker_in_marker_windows(goggles_cam, ccc, rng, backend):
    """A moving target tracked in the marker windows: the same statuses as the window tracker and
    poses within a tenth of a millimetre; a jump beyond the windows falls back to the wider search."""
    from fiducial_nav.track import Tracker

    poses = [look_at([0.1 + 0.01 * i, 0.05, -1.2]) for i in range(6)]
    imgs = [render_target(goggles_cam, ccc, R, t, imaging=Imaging(blur=1.0, noise=2.0, supersample=2), rng=rng)
            for R, t in poses]
    imgs.append(np.roll(imgs[-1], 30, axis=1))  # a 30 px jump: more than the marker windows allow
    a = Tracker(goggles_cam, ccc)
    b = Tracker(goggles_cam, ccc, marker_search=backend, pose_backend=backend, filter_backend=backend)
    searches = []
    for i, img in enumerate(imgs):
        ra, rb = a.step(img, 0.1 * i), b.step(img, 0.1 * i)
        assert ra.status == rb.status == "ok"
        assert np.linalg.norm(rb.pose[1] - ra.pose[1]) < 1e-4
        searches.append(rb.search)
    assert searches[:6] == ["full"] + ["markers"] * 5
    assert searches[6] == "markers+roi"  # the jump: the marker windows miss, the target's window finds it


def test_marker_windows_follow_the_image_motion(goggles_cam, ccc, rng):
    """A target sliding 15 px a frame (more than the windows' slack of ~0.6 marker radii): the
    windows are centred where the last two detections say the markers go, so from the third frame
    on the marker windows alone find it."""
    from fiducial_nav.track import Tracker

    img = render_target(goggles_cam, ccc, *look_at([0.0, 0.02, -1.2]), imaging=Imaging(blur=1.0, noise=2.0), rng=rng)
    tr = Tracker(goggles_cam, ccc, marker_search="warp", pose_backend="warp", filter_backend="warp")
    searches = [tr.step(np.roll(img, 15 * i - 60, axis=1), 0.1 * i).search for i in range(8)]
    assert searches == ["full", "markers+roi"] + ["markers"] * 6, searches
