"""Benchmark cases for `hpec bench stereo`: the project's SGM or BM and OpenCV's matchers on the same
pair and disparity range, timed interleaved, every one scored against the ground truth.

OpenCV settings are those of ``../shared/ANCHORS.md``: grey by RGB2GRAY, ``cv2.setNumThreads(2)``,
disparity = output / 16, invalid where output <= 0.

What is timed: OpenCV's ``compute`` (host images in, host disparity out); the project on the CPU
the same (upload, run, fetch); on a GPU the run alone, the images and disparity staying on the
device, as libSGM's figures are taken.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hpec import backends, system
from hpec.bench import Case
from hpec.kernels._bench import versions_for
from hpec.kernels.bm import BMParams
from hpec.kernels.sgm import SGMParams
from hpec.stereo import disparity_from_fixed, make_plan, to_grey
from hpec.stereo.data import StereoPair
from hpec.stereo.metrics import evaluate

OPENCV_IMPLS = ("opencv_bm", "opencv_sgbm_hh", "opencv_sgbm", "opencv_sgbm_3way")
SCORES = (("bad2_total", "%"), ("bad2_valid", "%"), ("density", "%"), ("avgerr", "px"))


def _score(gt):
    def score(disp):
        m = evaluate(disp, gt)
        return {k: (m[k], unit) for k, unit in SCORES}

    return score


def opencv_matcher(impl: str, num_d: int, min_d: int = 0):
    import cv2

    if impl == "opencv_bm":
        return cv2.StereoBM_create(numDisparities=num_d, blockSize=9)
    modes = {"opencv_sgbm_hh": cv2.STEREO_SGBM_MODE_HH, "opencv_sgbm": cv2.STEREO_SGBM_MODE_SGBM,
             "opencv_sgbm_3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY}
    if impl not in modes:
        raise ValueError(f"OpenCV matcher must be one of {', '.join(OPENCV_IMPLS)}, got {impl!r}")
    return cv2.StereoSGBM_create(minDisparity=min_d, numDisparities=num_d, blockSize=5, P1=8 * 25, P2=32 * 25,
                                 disp12MaxDiff=1, preFilterCap=0, uniquenessRatio=10, speckleWindowSize=100,
                                 speckleRange=2, mode=modes[impl])


def opencv_case(impl: str, pair: StereoPair, num_d: int, workload: str) -> Case:
    import cv2

    if num_d % 16:
        raise ValueError(f"OpenCV needs num_disparities divisible by 16, got {num_d}")
    cv2.setNumThreads(2)
    grey = [cv2.cvtColor(im, cv2.COLOR_RGB2GRAY) for im in (pair.left, pair.right)]

    def prepare():
        return {"m": opencv_matcher(impl, num_d), "out": None}

    def run(st):
        st["out"] = st["m"].compute(grey[0], grey[1])

    def fetch(st):
        d = st["out"].astype(np.float32) / 16
        d[d <= 0] = np.nan
        return d

    return Case(kernel="stereo", impl=impl, backend="opencv", device="cpu", device_name=system.cpu_model(),
                workload=workload, prepare=prepare, run=run, fetch=fetch, score=_score(pair.gt),
                params={"num_disparities": num_d, "threads": 2}, threads=2,
                versions=system.package_versions(("numpy", "opencv-python-headless")), anchor=True, label=impl)


def project_case(method: str, backend: str, device: str, pair: StereoPair, num_d: int, params, workload: str) -> Case:
    """The project's ``method`` ("sgm" or "bm") with ``params`` on (backend, device)."""
    rt = backends.get_runtime(backend, device)
    left, right = to_grey(pair.left), to_grey(pair.right)
    impl = f"hpec_sgm{params.paths}" if method == "sgm" else "hpec_bm"

    def prepare():
        plan = make_plan(method, left.shape, 0, num_d, params, backend=backend, device=device)
        plan.upload(left, right)
        return plan

    def run(plan):
        if host:  # as OpenCV's compute: the images in and the disparity out are host arrays
            plan.upload(left, right)
            plan.run()
            plan.fetch()
        else:
            plan.run()

    host = not rt.is_cuda
    return Case(kernel="stereo", impl=impl, backend=rt.backend, device=rt.device,
                device_name=rt.device_name, workload=workload, prepare=prepare, run=run,
                sync=rt.synchronize, fetch=lambda plan: disparity_from_fixed(plan.fetch(), 0), score=_score(pair.gt),
                params={"method": method, "num_disparities": num_d,
                        "timed": "upload, run and fetch (host arrays, as OpenCV)" if host else "run (device-resident)",
                        **dataclasses.asdict(params), **rt.notes},
                threads=rt.threads, versions=versions_for(rt.backend), init_s=rt.init_s, label=f"{rt.backend}_{impl}")


def cases(pair: StereoPair, *, backends_: list[str], device: str, num_d: int, method: str = "sgm", paths: int = 8,
          params=None, anchors=OPENCV_IMPLS) -> list[Case]:
    """The project's matcher on each backend, and the OpenCV anchors, on one pair.

    Default parameters: SGM as libSGM with ``paths``; BM as the anchors' StereoBM (block 9).
    """
    if params is None:
        params = SGMParams(paths=paths) if method == "sgm" else BMParams(block_size=9)
    h, w = pair.gt.shape
    workload = f"{pair.name} {w}x{h} D={num_d}"
    out = [opencv_case(impl, pair, num_d, workload) for impl in anchors]
    out += [project_case(method, b, device, pair, num_d, params, workload) for b in backends_]
    return out
