"""Benchmark cases for `hpec bench fiducial`: one 640x480 frame through detection, exterior
orientation and the MEKF, and, in the same run, OpenCV's ArUco ``detectMarkers`` on a 640x480
frame holding one 200 px marker under a perspective warp with sigma = 2 noise (the anchor, set up
as ``../shared/ANCHORS.md`` says).

The project's frame is the CCC target rendered at ~1 m, 20 deg off axis, blur 1 px and noise
sigma = 2 DN. Stages are timed as cases of their own (``detect``, ``pose``, ``filter``) and
together (``frame``). ``pose`` is the tracking configuration: warm start from the previous
frame's pose, ``max_iterations`` Haralick iterations (2, as the thesis ran on the Goggles),
Gauss-Newton refinement and the centroid-bias correction; no search for the second planar
minimum (that runs on a track's first frame, ``pose_cold``, timed separately). ``frame`` is
:class:`fiducial_nav.track.Tracker` on a running track: detection in the window around the
last detection (margin 0.3x its size), then pose and filter; ``frame_full_search`` searches the
whole frame every time, the cost of a track's first frame or of one lost. Everything here
is numpy + OpenCV on one CPU thread (OpenCV's own threads left at its default)."""

from __future__ import annotations

import numpy as np

from hpec import system
from hpec.bench import Case, Work

ARUCO_SIZE_PX = 200


def aruco_frame(rng, size=(640, 480), marker_px: int = ARUCO_SIZE_PX, noise: float = 2.0) -> np.ndarray:
    """One DICT_4X4_50 marker (id 0) of ``marker_px`` on a white 640x480 frame, warped by a mild
    perspective, with Gaussian noise."""
    import cv2

    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    m = cv2.aruco.generateImageMarker(d, 0, marker_px)
    w, h = size
    canvas = np.full((h, w), 255, np.uint8)
    q = marker_px + 2 * marker_px // 6  # white quiet zone around the marker
    tile = np.full((q, q), 255, np.uint8)
    o = (q - marker_px) // 2
    tile[o:o + marker_px, o:o + marker_px] = m
    src = np.float32([[0, 0], [q, 0], [q, q], [0, q]])
    cx, cy = w / 2, h / 2
    s = marker_px / 2
    dst = np.float32([[cx - s, cy - s * 0.9], [cx + s * 0.95, cy - s], [cx + s, cy + s], [cx - s * 0.9, cy + s * 0.95]])
    dst = (dst - [cx, cy]) * (q / marker_px) + [cx, cy]
    H = cv2.getPerspectiveTransform(src, dst.astype(np.float32))
    img = cv2.warpPerspective(tile, H, (w, h), dst=canvas, borderMode=cv2.BORDER_TRANSPARENT, flags=cv2.INTER_LINEAR)
    img = np.clip(img.astype(np.float64) + rng.normal(0, noise, img.shape), 0, 255)
    return np.round(img).astype(np.uint8)


def fiducial_frame(rng, camera=None, target=None):
    """(image, camera, target, R, t): the project's benchmark frame (module docstring)."""
    from fiducial_nav.camera import Camera
    from fiducial_nav.render import Imaging, look_at, render_target
    from fiducial_nav.target import Target

    camera = camera or Camera(600.0, 600.0, 319.5, 239.5, 640, 480, (-0.2, 0.05, 0.001, -0.001, 0.0))
    target = target or Target.default()
    a = np.radians(20.0)
    R, t = look_at([np.sin(a), 0.05, -np.cos(a)])
    img = render_target(camera, target, R, t, imaging=Imaging(blur=1.0, noise=2.0), rng=rng)
    return img, camera, target, R, t


def cases(rng=None, max_iterations: int = 2, compiled: bool = False) -> list[Case]:
    """The pipeline's cases (module docstring) with ArUco; ``compiled`` adds the tracked frame
    with its detection, pose and filter step as compiled Warp CPU kernels (``marker_search``,
    ``pose_backend`` and ``filter_backend`` "warp"), and those three stages on their own."""
    import cv2

    from fiducial_nav.detect import detect
    from fiducial_nav.mekf import MEKF
    from fiducial_nav.pose import estimate_pose

    rng = rng or np.random.default_rng(0)
    cpu = system.cpu_model()
    versions = system.package_versions(("numpy", "opencv-python-headless"))
    frames = [Work("frames_per_s", 1.0, "frames/s")]

    aimg = aruco_frame(rng)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50),
                                  cv2.aruco.DetectorParameters())

    def aruco_check(res):
        corners, ids, _ = res
        if ids is None or ids.ravel().tolist() != [0]:
            raise AssertionError(f"ArUco should find marker 0 alone, found {None if ids is None else ids.ravel().tolist()}")

    out = [Case(kernel="fiducial", impl="opencv_aruco", backend="opencv", device="cpu", device_name=cpu,
                workload=f"640x480, one {ARUCO_SIZE_PX} px DICT_4X4_50 marker, sigma 2 noise",
                prepare=lambda: {}, run=lambda st: st.__setitem__("r", det.detectMarkers(aimg)),
                fetch=lambda st: st["r"], check=aruco_check, work=frames, threads=cv2.getNumThreads(),
                params={"call": "ArucoDetector.detectMarkers", "opencv_threads": cv2.getNumThreads()},
                versions=versions, anchor=True, label="opencv_aruco")]

    img, cam, tgt, R, t = fiducial_frame(rng)

    def check_detection(d):
        if not d.ok:
            raise AssertionError(f"benchmark frame not detected: {d.status} ({d.message})")

    d0 = detect(img, tgt)
    check_detection(d0)
    p0 = estimate_pose(d0.centres, cam, tgt)
    warm = (p0.R, p0.t)
    workload = "640x480 CCC target at 1 m, 20 deg off axis, blur 1 px, noise sigma 2"
    common = dict(kernel="fiducial", backend="numpy", device="cpu", device_name=cpu, workload=workload,
                  work=frames, threads=1, versions=versions)
    track = dict(warm=warm, max_iterations=max_iterations, second_minimum=False)

    def check_pose(p):
        err = np.linalg.norm(p.t - t)
        if err > 0.005:
            raise AssertionError(f"pose off by {err * 1e3:.1f} mm")

    def filt_prepare(backend="numpy"):
        f = MEKF(backend=backend)
        f.update(p0.R, p0.t)
        return {"f": f}

    def tracker_prepare(margin, **kw):
        def prepare():
            from fiducial_nav.track import Tracker

            tr = Tracker(cam, tgt, pose_iterations=max_iterations, roi_margin=margin, **kw)
            tr.step(img, 0.0)  # the track's first frame: full search, cold pose, filter start
            tr.step(img, 0.1)  # its first tracked frame (the marker windows' plan made, outside the timing)
            return {"tr": tr, "t": 0.1}
        return prepare

    def frame(st):
        st["t"] += 0.1
        r = st["tr"].step(img, st["t"])
        if r.pose is None:
            raise AssertionError(f"frame lost: {r.status}")
        st["p"], st["search"] = r.pose, r.search

    def frame_in_marker_windows(st):
        frame(st)
        if st["search"] != "markers":  # a frame that needed the wider searches is not the case timed
            raise AssertionError(f"tracked frame searched {st['search']!r}, not the marker windows alone")

    def pose_of(st):
        from fiducial_nav.pose import PoseResult

        return PoseResult(st["p"][0], st["p"][1], 0.0, 0.0, 0, True)

    out += [
        Case(impl="detect", prepare=lambda: {}, run=lambda st: st.__setitem__("d", detect(img, tgt)),
             fetch=lambda st: st["d"], check=check_detection,
             params={"threshold": "adaptive"}, label="detect", **common),
        Case(impl="pose", prepare=lambda: {}, run=lambda st: st.__setitem__("p", estimate_pose(d0.centres, cam, tgt, **track)),
             fetch=lambda st: st["p"], check=check_pose, params={"max_iterations": max_iterations, "warm": True,
                                                                 "second_minimum": False}, label="pose", **common),
        Case(impl="pose_cold", prepare=lambda: {}, run=lambda st: st.__setitem__("p", estimate_pose(d0.centres, cam, tgt)),
             fetch=lambda st: st["p"], check=check_pose, params={"max_iterations": 10, "warm": False,
                                                                 "second_minimum": True}, label="pose_cold", **common),
        Case(impl="filter", prepare=filt_prepare, run=lambda st: st["f"].step(0.1, warm), fetch=lambda st: st["f"],
             params={"dt": 0.1}, label="filter", **common),
        Case(impl="frame", prepare=tracker_prepare(0.3), run=frame, fetch=pose_of, check=check_pose,
             params={"stages": "detect in the window around the last detection (margin 0.3x its size) + pose "
                               "(tracking) + filter", "max_iterations": max_iterations}, label="frame", **common),
        Case(impl="frame_full_search", prepare=tracker_prepare(None), run=frame, fetch=pose_of, check=check_pose,
             params={"stages": "detect over the whole frame + pose (tracking) + filter",
                     "max_iterations": max_iterations}, label="frame_full_search", **common),
    ]
    if compiled:
        from fiducial_nav.detect import MarkerTracker
        from fiducial_nav.pose import TrackingPose

        versions_w = system.package_versions(("numpy", "opencv-python-headless", "warp-lang"))
        warp = dict(common, backend="warp", versions=versions_w)
        mt, tp = MarkerTracker(tgt, backend="warp"), TrackingPose(cam, tgt, max_iterations=max_iterations, backend="warp")
        out += [
            Case(impl="detect_markers", prepare=lambda: {}, run=lambda st: st.__setitem__("d", mt.detect(img, d0)),
                 fetch=lambda st: st["d"], check=check_detection, label="detect_markers_warp",
                 params={"search": "four marker windows around the last detection", "kernel": "warp cpu, one thread",
                         "threshold": "adaptive (OpenCV, over the windows' box grown by half the block: the frame's)"}, **warp),
            Case(impl="pose", prepare=lambda: {}, run=lambda st: st.__setitem__("p", tp.solve(d0.centres, warm)),
                 fetch=lambda st: st["p"], check=check_pose, label="pose_warp",
                 params={"max_iterations": max_iterations, "warm": True, "second_minimum": False,
                         "kernel": "warp cpu, one thread"}, **warp),
            Case(impl="filter", prepare=lambda: filt_prepare("warp"), run=lambda st: st["f"].step(0.1, warm),
                 fetch=lambda st: st["f"], params={"dt": 0.1, "kernel": "warp cpu, one thread"}, label="filter_warp",
                 **warp),
            Case(impl="frame", prepare=tracker_prepare(0.3, marker_search="warp", pose_backend="warp", filter_backend="warp"),
                 run=frame_in_marker_windows,
                 fetch=pose_of, check=check_pose, label="frame_warp",
                 params={"stages": "detect in four marker windows (Warp kernel; the target's window, then the whole "
                                   "frame, if that fails) + pose (Warp kernel, tracking) + filter (Warp kernel)",
                         "max_iterations": max_iterations}, **warp),
        ]
    return out


def kernel_cases(backend: str, device: str, rng=None) -> list[Case]:
    """The detector's image kernels on one backend: the adaptive threshold (block 51, offset 7)
    and 8-connected labelling with statistics of the benchmark frame, the mask staying on the
    device between the two; checked against OpenCV (adaptiveThreshold, SAUF labelling)."""
    from hpec import backends
    from hpec.kernels import ccl, threshold
    from hpec.kernels._bench import versions_for

    rng = rng or np.random.default_rng(0)
    img = fiducial_frame(rng)[0]
    want = ccl.components(threshold.dark_mask(img), 8)
    rt = backends.get_runtime(backend, device)

    def prepare():
        t = threshold.plan(img.shape, backend=backend, device=device)
        t.upload(img)
        c = ccl.plan(img.shape, 8, backend=backend, device=device)
        if backend != "numpy":
            c.mask = t.out  # the labelling reads the threshold's output where it lies
        return t, c

    def run(st):
        t, c = st
        t.run()
        if backend == "numpy":
            c.upload(t.fetch())
        c.run()

    def check(got):
        same = got[0] == want[0] and all(np.array_equal(a, b, equal_nan=(k == 2)) for k, (a, b) in
                                         enumerate(zip(got[1:], want[1:])))
        if not same:
            raise AssertionError(f"{backend}: labels differ from OpenCV's ({got[0]} vs {want[0]} components)")

    return [Case(kernel="fiducial", impl="threshold_ccl", backend=rt.backend, device=rt.device,
                 device_name=rt.device_name, workload="640x480 CCC target at 1 m, 20 deg off axis, blur 1 px, noise sigma 2",
                 prepare=prepare, run=run, sync=rt.synchronize, fetch=lambda st: st[1].fetch(), check=check,
                 work=[Work("frames_per_s", 1.0, "frames/s")], threads=rt.threads, versions=versions_for(rt.backend),
                 init_s=rt.init_s, label=f"threshold_ccl_{rt.backend}",
                 params={"threshold": "adaptive mean, block 51, offset 7", "connectivity": 8,
                         "reference": "cv2.adaptiveThreshold + connectedComponentsWithStats (SAUF)", **rt.notes})]
