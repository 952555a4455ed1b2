"""Optics API: two cameras captured together on a drift-free fixed-rate schedule.

``init_two_cameras(source, rate_hz=10, exposure=None, resolution=(640, 480))`` then ``start()``;
``capture_two_images()`` blocks until the next tick ``t0 + k / rate`` (monotonic clock) and
returns a :class:`StereoFrame`, or None when a recorded source is exhausted; ``close()``.
A call that comes after its tick by more than a period skips the ticks it missed (counted as
``dropped``); one that comes after its tick (by more than 5 % of a period or 2 ms) but within the
period is served at once and counted ``late``. Nothing is hidden: ``stats`` holds both.

Sources: an image folder in the EuRoC layout (``mav0/cam0/data.csv`` + ``data/*.png``, and cam1;
the frame nearest each tick in recording time), ``video:LEFT,RIGHT`` (two video files, frame k at
tick k), ``camera:I,J`` (two OpenCV camera indices), or a callable ``render(t) -> (left,
right)`` (the fiducial renderer driven by a simulation, for instance).
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class StereoFrame:
    index: int  # tick number
    left: np.ndarray
    right: np.ndarray
    t_left: float  # source timestamp, s (recording time, or the tick time for live/rendered sources)
    t_right: float
    tick: float  # the scheduled capture time, s since start (monotonic)
    captured: float  # when it was returned, s since start


@dataclass
class OpticsStats:
    frames: int = 0
    late: int = 0
    dropped: int = 0


def _read_euroc(cam_dir: Path):
    rows = []
    with open(cam_dir / "data.csv") as f:
        for r in csv.reader(f):
            if r and not r[0].startswith("#"):
                rows.append((int(r[0]) * 1e-9, cam_dir / "data" / r[1].strip()))
    if not rows:
        raise ValueError(f"{cam_dir}/data.csv lists no frames")
    return rows


class _Euroc:
    def __init__(self, root: Path):
        mav0 = root / "mav0" if (root / "mav0").is_dir() else root
        if not (mav0 / "cam0" / "data.csv").is_file() or not (mav0 / "cam1" / "data.csv").is_file():
            raise ValueError(f"{root}: not a EuRoC folder (mav0/cam0/data.csv and mav0/cam1/data.csv)")
        self.left, self.right = _read_euroc(mav0 / "cam0"), _read_euroc(mav0 / "cam1")
        self.t0 = self.left[0][0]
        self.tl = np.array([t for t, _ in self.left])
        self.tr = np.array([t for t, _ in self.right])

    def grab(self, k, t_since):
        import cv2

        want = self.t0 + t_since
        if want > self.tl[-1] + 1e-6:
            return None
        i = int(np.argmin(np.abs(self.tl - want)))
        j = int(np.argmin(np.abs(self.tr - self.tl[i])))
        imgs = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in (self.left[i][1], self.right[j][1])]
        if any(im is None for im in imgs):
            raise ValueError(f"unreadable frame {self.left[i][1]} or {self.right[j][1]}")
        return imgs[0], imgs[1], self.tl[i], self.tr[j]

    def close(self):
        pass


class _Captures:
    def __init__(self, a, b, what):
        import cv2

        self.caps = [cv2.VideoCapture(a), cv2.VideoCapture(b)]
        if not all(c.isOpened() for c in self.caps):
            self.close()
            raise ValueError(f"cannot open {what} {a!r} and {b!r}")

    def grab(self, k, t_since):
        import cv2

        oks = [c.grab() for c in self.caps]  # grab both first: the two exposures as close as possible
        if not all(oks):
            return None
        out = []
        for c in self.caps:
            ok, im = c.retrieve()
            if not ok:
                return None
            out.append(im if im.ndim == 2 else cv2.cvtColor(im, cv2.COLOR_BGR2GRAY))
        return out[0], out[1], t_since, t_since

    def close(self):
        for c in self.caps:
            c.release()


class _Render:
    def __init__(self, fn):
        self.fn = fn

    def grab(self, k, t_since):
        r = self.fn(t_since)
        if r is None:
            return None
        return r[0], r[1], t_since, t_since

    def close(self):
        pass


class Optics:
    def __init__(self, source, rate_hz: float = 10.0, exposure=None, resolution=(640, 480)):
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and 0 < rate_hz <= 1000):
            raise ValueError(f"rate_hz must be in (0, 1000], got {rate_hz!r}")
        self.rate, self.period = float(rate_hz), 1.0 / rate_hz
        self.tolerance = min(0.05 * self.period, 0.002)  # a frame served this far after its tick is on time
        self.resolution, self.exposure = tuple(resolution), exposure
        if callable(source):
            self.src = _Render(source)
        elif isinstance(source, str) and source.startswith("video:"):
            a, b = source[6:].split(",")
            self.src = _Captures(a, b, "videos")
        elif isinstance(source, str) and source.startswith("camera:"):
            a, b = (int(v) for v in source[7:].split(","))
            self.src = _Captures(a, b, "cameras")
            import cv2

            for c in self.src.caps:
                c.set(cv2.CAP_PROP_FRAME_WIDTH, resolution[0])
                c.set(cv2.CAP_PROP_FRAME_HEIGHT, resolution[1])
                if exposure is not None:
                    c.set(cv2.CAP_PROP_EXPOSURE, exposure)
        else:
            p = Path(source)
            if not p.exists():
                raise ValueError(f"optics source {source!r}: no such folder, and not video:/camera: or a callable")
            self.src = _Euroc(p)
        self.stats = OpticsStats()
        self.t0 = None
        self.k = 0

    def start(self) -> None:
        self.t0 = time.monotonic()
        self.k = 0

    def capture_two_images(self) -> StereoFrame | None:
        if self.t0 is None:
            raise RuntimeError("call start() before capture_two_images()")
        now = time.monotonic() - self.t0
        tick = self.k * self.period
        if now > tick + self.period:  # whole periods missed: those frames are dropped
            missed = int((now - tick) // self.period)
            self.stats.dropped += missed
            self.k += missed
            tick = self.k * self.period
        if now > tick + self.tolerance:
            self.stats.late += 1
        elif now < tick:
            time.sleep(tick - now)  # (after the tick but within the tolerance: on time, served now)
        g = self.src.grab(self.k, tick)
        if g is None:
            return None
        left, right, tl, tr = g
        f = StereoFrame(self.k, left, right, float(tl), float(tr), tick, time.monotonic() - self.t0)
        self.k += 1
        self.stats.frames += 1
        return f

    def close(self) -> None:
        self.src.close()


def init_two_cameras(source, rate_hz: float = 10.0, exposure=None, resolution=(640, 480)) -> Optics:
    return Optics(source, rate_hz, exposure, resolution)
