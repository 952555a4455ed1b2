"""The per-frame pipeline: detect -> exterior orientation (warm-started from the last pose) ->
MEKF, with per-stage timing; frame sources (an image folder, a video file); CSV of states; and
synthetic scenarios (the thesis' Table 3.6 manoeuvres) rendered, tracked and compared with the
truth."""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fiducial_nav.camera import Camera
from fiducial_nav.detect import DetectParams, MarkerTracker, detect
from fiducial_nav.mekf import MEKF, MEKFParams, quaternion_from_matrix
from fiducial_nav.pose import TrackingPose, estimate_pose
from fiducial_nav.target import Target

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm")


@dataclass
class FrameResult:
    index: int
    time: float
    status: str  # detection status
    filter_status: str
    pose: tuple | None  # (R, t) measured, or None
    ms: dict = field(default_factory=dict)  # per stage
    search: str = "full"  # the searches made, joined by "+": "markers" (four marker windows), "roi" (the
    # window around the last detection), "full" (the whole frame); e.g. "roi", "full", "roi+full"


def search_window(d, shape, margin: float) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1): the window a tracker searches after detection ``d``: the markers' box
    grown by ``margin`` times its size on every side (so the target may move by about its own
    size between frames), clipped to an image of ``shape``."""
    r = d.radii[:, None]
    lo, hi = (d.centres - r).min(axis=0), (d.centres + r).max(axis=0)
    m = margin * (hi - lo)
    H, W = shape[:2]
    x0, y0 = np.maximum(lo - m, 0).astype(int)
    x1, y1 = np.minimum(hi + m, [W, H]).astype(int)
    return (int(x0), int(y0), int(x1), int(y1))


class Tracker:
    """detect -> pose -> MEKF, one frame at a time. ``pose_iterations`` Haralick iterations per
    frame once a pose exists (the thesis ran 2 on the Goggles); the first frame of a track runs
    the full search (10 iterations and the second planar minimum). ``pose_backend`` runs the
    tracking frames' pose (:class:`fiducial_nav.pose.TrackingPose`): numpy, or one compiled Warp
    kernel on the CPU (the same pose to rounding); a track's first pose is numpy's either way.
    ``marker_search`` ("numpy" or "warp", default None: off) first looks for the target in four
    small windows around its markers' predicted centres (moving in the image as between the last
    two detections) (:class:`fiducial_nav.detect.MarkerTracker`,
    the compiled kernel on "warp"), then, when that fails, in the window around the whole target
    (``roi_margin``) and then the whole frame; ``FrameResult.search`` names the searches made.
    ``filter_backend`` "warp" runs each MEKF step as one compiled kernel on the CPU (the same
    states to rounding)."""

    def __init__(self, camera: Camera, target: Target, *, detect_params: DetectParams = DetectParams(),
                 mekf_params: MEKFParams | None = None, pose_iterations: int = 2, roi_margin: float | None = 0.3,
                 backend: str = "numpy", device: str = "cpu", pose_backend: str = "numpy",
                 marker_search: str | None = None, filter_backend: str = "numpy"):
        if not isinstance(pose_iterations, int) or pose_iterations < 1:
            raise ValueError(f"pose_iterations must be a positive integer, got {pose_iterations!r}")
        self._pose = TrackingPose(camera, target, max_iterations=pose_iterations, backend=pose_backend)
        self._markers = None if marker_search is None else MarkerTracker(target, detect_params, backend=marker_search)
        self._seen = []  # (time, detection) of the last two consecutive detections: the last one, and the image motion
        if roi_margin is not None and not (isinstance(roi_margin, (int, float)) and 0 <= roi_margin < float("inf")):
            raise ValueError(f"roi_margin must be None or a finite number >= 0, got {roi_margin!r}")
        self.roi_margin = roi_margin
        self.backend, self.device = backend, device  # where detection's threshold and labelling run
        self.camera, self.target, self.detect_params = camera, target, detect_params
        self.filter = MEKF(mekf_params, backend=filter_backend)
        self.pose_iterations = pose_iterations
        self.last = None
        self.last_time = None
        self.index = 0

    def step(self, image, t: float) -> FrameResult:
        if not (isinstance(t, (int, float)) and math.isfinite(t)):
            raise ValueError(f"frame time must be a finite number of seconds, got {t!r}")
        if self.last_time is not None and t <= self.last_time:
            raise ValueError(f"frame times must increase: {t} after {self.last_time}")
        ms = {}
        a = time.perf_counter()
        d, tried = None, []
        last = self._seen[-1][1] if self._seen else None
        if self._markers is not None and last is not None:
            d = self._markers.detect(image, last, self._predicted_centres(t))
            tried.append("markers")
        if (d is None or not d.ok) and self.roi_margin is not None and last is not None:
            # the window around the last detection, worked out only when needed
            box = self._window(last, image.shape)
            d = detect(image, self.target, self.detect_params, roi=box, backend=self.backend, device=self.device)
            tried.append("roi")
        if d is None or not d.ok:  # no window yet, or the target left it: search the whole frame
            d = detect(image, self.target, self.detect_params, backend=self.backend, device=self.device)
            tried.append("full")
        search = "+".join(tried)
        self._seen = (self._seen[-1:] + [(float(t), d)]) if d.ok else []
        b = time.perf_counter()
        ms["detect"] = (b - a) * 1e3
        meas = None
        if d.ok:
            if self.last is None:
                p = estimate_pose(d.centres, self.camera, self.target)
            else:
                p = self._pose.solve(d.centres, self.last)
            meas = (p.R, p.t)
        c = time.perf_counter()
        ms["pose"] = (c - b) * 1e3
        if not self.filter.initialised:  # the first pose starts the filter
            fstat = self.filter.update(*meas).status if meas is not None else "waiting"
        else:
            fstat = self.filter.step(t - self.last_time, meas).status
        ms["filter"] = (time.perf_counter() - c) * 1e3
        ms["frame"] = sum(ms.values())
        if meas is not None:
            self.last = meas
        self.last_time = t
        res = FrameResult(self.index, float(t), d.status, fstat, meas, ms, search)
        self.index += 1
        return res

    def _predicted_centres(self, t: float):
        """The markers' centres at ``t`` moving as between the last two detections (constant image
        velocity), or the last centres when there is one detection; the marker windows' centres."""
        if len(self._seen) < 2:
            return None
        (t0, d0), (t1, d1) = self._seen
        return d1.centres + (d1.centres - d0.centres) * ((t - t1) / (t1 - t0))

    def _window(self, d, shape):
        """The next frame's search window (:func:`search_window`), None without ``roi_margin``."""
        return None if self.roi_margin is None else search_window(d, shape, self.roi_margin)

    def row(self, res: FrameResult) -> dict:
        """One CSV row: time, status, stage times, the measured pose, the filtered state and
        its covariance diagonal (standard deviations)."""
        f = self.filter
        row = {"frame": res.index, "time_s": res.time, "status": res.status, "search": res.search,
               "filter": res.filter_status}
        row.update({f"ms_{k}": round(v, 4) for k, v in res.ms.items()})
        names = ("x", "y", "z")
        if res.pose is not None:
            q = quaternion_from_matrix(res.pose[0])
            row.update({f"meas_t{n}": v for n, v in zip(names, res.pose[1])})
            row.update({f"meas_q{n}": v for n, v in zip("wxyz", q)})
        else:
            row.update({f"meas_t{n}": "" for n in names} | {f"meas_q{n}": "" for n in "wxyz"})
        if f.initialised:
            row.update({f"p{n}": v for n, v in zip(names, f.p)} | {f"v{n}": v for n, v in zip(names, f.v)})
            row.update({f"q{n}": v for n, v in zip("wxyz", f.q)} | {f"w{n}": v for n, v in zip(names, f.w)})
            labels = [f"sigma_{s}{n}" for s in ("p", "v", "theta", "w") for n in names]
            row.update(dict(zip(labels, f.sigma)))
        return row


def frames(source, rate_hz: float = 10.0):
    """(time, grey image) from an image folder (sorted names; times at ``rate_hz``) or a video
    file (its own timestamps when it has them)."""
    import cv2

    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be a positive number of frames per second, got {rate_hz!r}")
    src = Path(source)
    if src.is_dir():
        files = sorted(p for p in src.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise ValueError(f"{src}: no images ({', '.join(IMAGE_SUFFIXES)})")
        for i, p in enumerate(files):
            im = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
            if im is None:
                raise ValueError(f"{p}: not a readable image")
            yield i / rate_hz, im
        return
    if not src.exists():
        raise ValueError(f"{src}: no such file or folder")
    cap = cv2.VideoCapture(str(src))
    if not cap.isOpened():
        raise ValueError(f"{src}: not a readable video")
    i = 0
    try:
        while True:
            ok, im = cap.read()
            if not ok:
                break
            ts = cap.get(cv2.CAP_PROP_POS_MSEC) / 1e3
            yield (ts if ts > 0 or i == 0 else i / rate_hz), cv2.cvtColor(im, cv2.COLOR_BGR2GRAY)
            i += 1
    finally:
        cap.release()
    if i == 0:
        raise ValueError(f"{src}: no frames could be read")


def write_csv(rows, path) -> Path:
    rows = list(rows)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(p, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, restval="")
        w.writeheader()
        w.writerows(rows)
    return p


# --- scenarios ---------------------------------------------------------------------------

SCENARIOS = {
    # the thesis' Table 3.6 manoeuvres, at 10 Hz for 20 s unless said
    "approach": "translation along the optical axis, 2.0 m -> 0.6 m at constant speed",
    "lateral": "translation perpendicular to the optical axis, x from -0.3 to +0.3 m at 1.2 m",
    "rotation": "rotation about the target's vertical axis, -40 deg -> +40 deg at 1.2 m",
}


def scenario_truth(name: str, duration: float = 20.0, rate_hz: float = 10.0):
    """Times and (R, t) of the target in the camera frame for a named scenario."""
    from fiducial_nav.mekf import exp_so3

    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    if not (duration > 0 and rate_hz > 0):
        raise ValueError("duration and rate must be positive")
    n = int(round(duration * rate_hz)) + 1
    ts = np.arange(n) / rate_hz
    s = ts / ts[-1]
    R0 = np.diag([1.0, 1.0, 1.0])  # target facing the camera, its y down as the image's
    out = []
    for u in s:
        if name == "approach":
            R, t = R0, np.array([0.02, -0.01, 2.0 - 1.4 * u])
        elif name == "lateral":
            R, t = R0, np.array([-0.3 + 0.6 * u, 0.01, 1.2])
        else:
            R, t = exp_so3([0.0, math.radians(-40 + 80 * u), 0.0]), np.array([0.0, 0.0, 1.2])
        out.append((R, t))
    return ts, out


def simulate(name: str, out_dir, camera: Camera | None = None, target: Target | None = None, *,
             duration: float = 20.0, rate_hz: float = 10.0, seed: int = 0, progress=None):
    """Render the scenario (blur 1 px, noise 2 DN), track it, and write ``track.csv`` (the
    tracker's rows plus the truth and errors), ``summary.csv`` and ``errors.png`` under
    ``out_dir``; returns the summary dict."""
    from fiducial_nav.mekf import log_so3
    from fiducial_nav.render import Imaging, render_target

    camera = camera or Camera(600.0, 600.0, 319.5, 239.5, 640, 480, (-0.2, 0.05, 0.001, -0.001, 0.0))
    target = target or Target.default()
    ts, truth = scenario_truth(name, duration, rate_hz)
    rng = np.random.default_rng(seed)
    tr = Tracker(camera, target)
    rows = []
    for i, (t, (R, p)) in enumerate(zip(ts, truth)):
        img = render_target(camera, target, R, p, imaging=Imaging(blur=1.0, noise=2.0), rng=rng)
        res = tr.step(img, float(t))
        row = tr.row(res)
        row.update({f"true_t{n}": v for n, v in zip("xyz", p)})
        if res.pose is not None:
            row["meas_pos_err_m"] = float(np.linalg.norm(res.pose[1] - p))
            row["meas_att_err_deg"] = math.degrees(float(np.linalg.norm(log_so3(R.T @ res.pose[0]))))
        if tr.filter.initialised:
            row["filt_pos_err_m"] = float(np.linalg.norm(tr.filter.p - p))
            row["filt_att_err_deg"] = math.degrees(float(np.linalg.norm(log_so3(R.T @ tr.filter.R))))
        rows.append(row)
        if progress:
            progress(i + 1, len(ts))
    out = Path(out_dir)
    write_csv(rows, out / "track.csv")
    detected = sum(r["status"] == "ok" for r in rows)

    def stat(key, f):
        v = np.array([r[key] for r in rows if key in r], np.float64)
        return float(f(v)) if v.size else float("nan")

    summary = {"scenario": name, "frames": len(rows), "detected": detected,
               "meas_pos_rms_m": stat("meas_pos_err_m", lambda v: np.sqrt(np.mean(v**2))),
               "filt_pos_rms_m": stat("filt_pos_err_m", lambda v: np.sqrt(np.mean(v**2))),
               "meas_att_rms_deg": stat("meas_att_err_deg", lambda v: np.sqrt(np.mean(v**2))),
               "filt_att_rms_deg": stat("filt_att_err_deg", lambda v: np.sqrt(np.mean(v**2))),
               "ms_frame_median": stat("ms_frame", np.median)}
    write_csv([summary], out / "summary.csv")
    _plot(rows, out / "errors.png", name)
    return summary


def _plot(rows, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = [r["time_s"] for r in rows]
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for key, lab in (("meas_pos_err_m", "measured"), ("filt_pos_err_m", "filtered")):
        ax[0].plot(t, [r.get(key, np.nan) * 1e3 for r in rows], label=lab)
    for key, lab in (("meas_att_err_deg", "measured"), ("filt_att_err_deg", "filtered")):
        ax[1].plot(t, [r.get(key, np.nan) for r in rows], label=lab)
    ax[0].set_ylabel("position error, mm")
    ax[1].set_ylabel("attitude error, deg")
    ax[1].set_xlabel("time, s")
    ax[0].legend()
    ax[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
