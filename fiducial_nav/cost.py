"""Cost model of one tracked fiducial frame (detection, tracking pose, MEKF step): operations by
type and the fewest DRAM bytes, as :class:`hpec.kernels._cost.Cost` stages, for the trade study
(``hpec study``'s ``fiducial_frame*`` workloads).

The model counts what the compiled path does (:mod:`fiducial_nav._markers_warp`,
:mod:`fiducial_nav._pose_warp`, :mod:`fiducial_nav._mekf_warp`), arithmetic and compares only
(no loads, stores, address arithmetic or loop control, as the other kernels' models), and applies
the same stage formulas to the numpy path's wider searches (the window around the target, the
whole frame), whose threshold, labelling and moments are the same work over more pixels:

- ``threshold``: OpenCV's adaptive mean (box filter by running sums along rows and columns, the
  mean scaled, the difference looked up), per pixel of the thresholded box.
- ``label``: the mask's runs, row by row (two compares and an add a pixel), each run joined to
  the touching runs of the row above by union-find, and the components' statistics by root run.
- ``candidates``: the (ring, hole) tests, a few compares a component (runs bound components).
- ``moments``: the refinement boxes (each ring's box grown by the reach + 1): the dilation as
  intervals row by row, the two histograms, the darkness look-up table, first moments.
- ``bias``: the 8 circles' outlines (``outline_points`` in all) through the camera model and the
  shoelace sums; ``undistort``: OpenCV's fixed-point iteration for four points; ``haralick``: each
  iteration's absolute orientation (``wp.svd3`` in float64: 8 sweeps of 3 Jacobi rotations, then a
  sort and a Givens QR, counted from Warp's ``svd.h``) and its error; ``gauss_newton``: each
  step's 4-point Jacobian, the 6x6 normal equations by LU, the rotation update.
- ``mekf``: the step as the kernel runs it, dense 12x12 products (predict, Joseph update, reset).

Pose and filter are float64; the roofline counts their flops at the FP32 peak (scalar float64
runs at the float32 rate on the CPUs here; a GPU's float64 rate is lower, so a GPU prediction of
these stages is a lower bound). Data-dependent counts (runs, pixels, iterations) are measured on
the frame by :func:`frame_work`. Minimum bytes: the thresholded pixels read once; the rest (mask,
runs, the filter's covariance) fits any cache the catalogue lists.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from hpec.kernels._cost import Cost, total  # noqa: F401 (total: the stages summed, for callers)

# float64 wp.svd3: 24 Jacobi conjugations (fmul 28, fma 14, fadd 6, fdiv 3, fsqrt 1, fcmp 1 each,
# from approximateGivensQuaternion and jacobiConjugation), plus A^T A, the quaternion to matrix,
# A V, the sort and three Givens QR rotations
_SVD3 = {"fmul": 24 * 28 + 60, "fma": 24 * 14 + 60, "fadd": 24 * 6 + 30, "fdiv": 24 * 3 + 6, "fsqrt": 24 + 6,
         "fcmp": 24 + 10}
# one point through R, t and the camera model (_xform, _distort, _pixel in _pose_warp)
_POINT = {"fmul": 3 + 7, "fma": 6 + 12, "fadd": 3, "fdiv": 2, "fcmp": 1}


# how many threads each stage's work can use: the threshold is per pixel; the compiled path
# labels, tests and refines a marker a thread (OpenCV's labelling is serial too); pose and filter
# are one chain of dependent steps
PARALLEL_WIDTH = {"threshold": None, "label": 4, "candidates": 4, "moments": 4, "bias": 1, "undistort": 1,
                  "haralick": 1, "gauss_newton": 1, "mekf": 1}


def narrow_share(stages: dict[str, Cost], width: int = 4) -> float:
    """Share of the frame's operations in stages that use at most ``width`` threads
    (:data:`PARALLEL_WIDTH`): the part a roofline over a whole many-core chip does not bound."""
    ops = {k: c.operations for k, c in stages.items()}
    narrow = sum(v for k, v in ops.items() if PARALLEL_WIDTH.get(k) is not None and PARALLEL_WIDTH[k] <= width)
    return narrow / sum(ops.values())


@dataclass(frozen=True)
class FrameWork:
    """The data-dependent counts of one frame: pixels thresholded, pixels labelled and their runs
    and rows, the refinement boxes' pixels and rows, the markers, the outline points of the bias
    correction, and the pose's iterations (undistortion passes, Haralick iterations,
    Gauss-Newton steps)."""

    threshold_px: int
    label_px: int
    runs: int
    label_rows: int
    refine_px: int
    refine_rows: int
    undistort_passes: int
    haralick_iterations: int
    gauss_newton_steps: int
    markers: int = 4
    outline_points: int = 512
    reach: int = 3

    def __post_init__(self):
        for k, v in self.__dict__.items():
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{k} must be a whole number >= 0, got {v!r}")


def _add(*parts: dict) -> dict:
    out: dict[str, int] = {}
    for p in parts:
        for k, v in p.items():
            out[k] = out.get(k, 0) + int(v)
    return out


def _scale(d: dict, n: int) -> dict:
    return {k: v * n for k, v in d.items()}


def frame_cost(w: FrameWork) -> dict[str, Cost]:
    """Per-stage cost of one tracked frame (module docstring)."""
    runs_per_row = w.runs / max(w.label_rows, 1)
    dil_checks = int(round(w.refine_rows * (2 * w.reach + 1) * runs_per_row))
    M = w.markers
    stages = {
        "threshold": Cost(ops={"int_add": 5 * w.threshold_px, "fmul": w.threshold_px}, bytes_min=w.threshold_px),
        "label": Cost(ops={"int_cmp": 2 * w.label_px + 10 * w.runs + 6 * w.runs,
                           "int_add": w.label_px + 4 * w.runs + 6 * w.runs, "int_mul": 2 * w.runs}),
        "candidates": Cost(ops={"int_cmp": 8 * w.runs, "fdiv": 4 * M, "fsqrt": 2 * M, "fma": 8 * M, "fcmp": 6 * M}),
        "moments": Cost(ops={"int_add": 3 * w.refine_px + 2 * dil_checks + 2 * 256 * M,
                             "int_cmp": 4 * w.refine_px + 2 * dil_checks + 2 * 2 * 256 * M,
                             "fadd": w.refine_px + 256 * M, "fma": w.refine_px + 3 * w.refine_rows,
                             "fmul": 256 * M, "fcmp": 2 * 256 * M, "fdiv": 3 * M}),
        # per outline point: the point through the model and the shoelace terms; per circle the
        # area and centroid, per marker the ring's centroid and its centre's projection
        "bias": Cost(ops=_add(_scale(_add(_POINT, {"fmul": 1, "fma": 3, "fadd": 3}), w.outline_points),
                              _scale({"fdiv": 3, "fmul": 2}, 2 * M),
                              _scale(_add(_POINT, {"fmul": 4, "fadd": 4, "fdiv": 2}), M))),
        "undistort": Cost(ops=_add(_scale({"fadd": 2, "fdiv": 2}, M),
                                   _scale({"fmul": 12, "fma": 7, "fadd": 5, "fdiv": 1, "fcmp": 3}, M * w.undistort_passes),
                                   _scale({"fma": 3, "fsqrt": 2, "fdiv": 6}, M))),
        # per iteration: centroids and the 3x3 correlation, svd3, R and t, new depths, the error
        "haralick": Cost(ops=_add(_scale(_add({"fadd": 24 + 4 * 9, "fma": 4 * 9, "fmul": 4 * 3 + 6}, _SVD3,
                                              {"fma": 2 * 27 + 9, "fmul": 12, "fadd": 3},
                                              _scale({"fma": 9 + 2, "fmul": 4, "fadd": 3, "fcmp": 1}, M),
                                              _scale({"fma": 9 + 2 + 3, "fmul": 4, "fadd": 6}, M)),
                                       w.haralick_iterations),
                                  _scale({"fma": 11, "fmul": 4, "fadd": 4}, M))),
        # per step: 4 points' projection and Jacobian rows, J^T J and J^T r, LU of 6x6 (70 fma,
        # 15 divisions, 21 back-substitution fma, 6 divisions), exp(w) and R update (27 fma)
        "gauss_newton": Cost(ops=_scale(_add(_scale({"fma": 9 + 2 * 36 + 12, "fmul": 3 + 14, "fadd": 3 + 4, "fdiv": 3},
                                                    M),
                                             {"fma": 70 + 21 + 27 + 9, "fdiv": 21, "fmul": 20, "fadd": 10, "fsqrt": 1,
                                              "fcmp": 6 + 21}), w.gauss_newton_steps)),
        # F P F^T (2 x 12^3 fma), the 6x6 inverse (Gauss-Jordan, 2 x 6^3 fma), K = P H^T S^-1
        # (12 x 6 x 6), K y, (I - KH) P (I - KH)^T (2 x 12^3), K R K^T (12 x 12 x 6 x 2 mults),
        # the reset G P G^T (2 x 12^3), symmetrising twice (144 adds and mults each), two exp_so3
        # and a log_so3 (~60 flops each)
        "mekf": Cost(ops={"fma": 2 * 1728 + 2 * 216 + 432 + 72 + 2 * 1728 + 2 * 1728 + 36, "fmul": 2 * 864 + 2 * 144 + 120,
                          "fadd": 2 * 144 + 30 + 60, "fdiv": 36 + 10, "fcmp": 20, "fsqrt": 3},
                     bytes_min=0),
    }
    return stages


def _runs(mask: np.ndarray) -> int:
    """Runs of equal value, row by row (the labelling's unit of work)."""
    m = np.asarray(mask)
    if m.size == 0:
        return 0
    return int(m.shape[0] + np.count_nonzero(m[:, 1:] != m[:, :-1]))


def frame_work(image, detection, search: str, *, camera, target, warm, params=None, tracker=None,
               roi_margin: float = 0.3, max_iterations: int = 2, refine_steps: int = 4) -> FrameWork:
    """:class:`FrameWork` of a tracked frame of ``image`` whose last detection is ``detection``
    (an ``ok`` one; the frame's markers where they were), searched as ``search``: "markers" (the
    four marker windows of ``tracker``, a :class:`~fiducial_nav.detect.MarkerTracker`), "roi" (the
    tracker's window around the target, ``roi_margin`` its size on each side) or "full" (the whole
    frame); ``warm`` the previous pose. Iteration counts are the pose's own on these centres."""
    from fiducial_nav.detect import DetectParams, Detection, MarkerTracker, dark_mask, grey, refine_box
    from fiducial_nav.pose import estimate_pose

    img = grey(image)
    if not isinstance(detection, Detection) or not detection.ok:
        raise ValueError("detection must be an 'ok' Detection (the frame's markers)")
    if search not in ("markers", "roi", "full"):
        raise ValueError(f"search must be 'markers', 'roi' or 'full', got {search!r}")
    params = params or DetectParams()
    H, W = img.shape
    reach = 3
    if search == "markers":
        tracker = tracker or MarkerTracker(target, params)
        reach = tracker.reach
        wins = tracker.windows(img.shape, detection.centres, detection.radii).tolist()
        thr = tracker.threshold_box(img.shape, np.asarray(wins))
    elif search == "roi":
        from fiducial_nav.track import search_window

        wins = [search_window(detection, img.shape, roi_margin)]
        thr = wins[0]
    else:
        wins = [(0, 0, W, H)]
        thr = wins[0]
    u0, v0, u1, v1 = thr
    mask = dark_mask(img[v0:v1, u0:u1], params)
    label_px = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in wins)
    runs = sum(_runs(mask[y0 - v0:y1 - v0, x0 - u0:x1 - u0]) for x0, y0, x1, y1 in wins)
    rows = sum(y1 - y0 for _, y0, _, y1 in wins)
    boxes = [refine_box(c.box, reach, img.shape) for c in detection.candidates[:4]]
    refine_px = sum((b[2] - b[0]) * (b[3] - b[1]) for b in boxes)
    refine_rows = sum(b[3] - b[1] for b in boxes)
    # iteration counts: the smallest count that gives the full run's result, bit for bit (the
    # undistortion of the detected centres: the kernel's bias-corrected ones are within a pixel)
    pixels = detection.centres
    full = camera.undistort(pixels)
    passes = next(k for k in range(1, 101) if np.array_equal(camera.undistort(pixels, iterations=k), full))
    pose = lambda steps: estimate_pose(detection.centres, camera, target, warm=warm, max_iterations=max_iterations,  # noqa: E731
                                       refine_steps=steps, second_minimum=False)
    p_full = pose(refine_steps)
    gn = next((k for k in range(refine_steps + 1) if np.array_equal(pose(k).t, p_full.t)), refine_steps)
    return FrameWork(int(u1 - u0) * int(v1 - v0), int(label_px), runs, int(rows), int(refine_px), int(refine_rows),
                     int(passes), int(p_full.iterations), int(gn), reach=reach)


@functools.lru_cache(maxsize=None)
def bench_frame_work(search: str) -> FrameWork:
    """:func:`frame_work` of ``hpec bench fiducial``'s frame on a running track
    (:func:`fiducial_nav.bench.fiducial_frame`: the target at 1 m, 20 deg off axis); computed once
    a search (the study asks for it per workload and for its README)."""
    from fiducial_nav.bench import fiducial_frame
    from fiducial_nav.detect import detect
    from fiducial_nav.pose import estimate_pose

    img, cam, tgt, R, t = fiducial_frame(np.random.default_rng(0))
    d = detect(img, tgt)
    if not d.ok:
        raise RuntimeError(f"the benchmark frame was not detected: {d.status}")
    p = estimate_pose(d.centres, cam, tgt)
    return frame_work(img, d, search, camera=cam, target=tgt, warm=(p.R, p.t))
