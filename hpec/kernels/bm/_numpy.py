"""numpy reference of SAD block matching; integer throughout, so Taichi and Warp agree bit for bit.

Conventions shared by all backends:
- prefilter ``xsobel``: Sobel x (3x3) with the border replicated, clipped to +-cap, plus cap.
- SAD(y, x, k) = sum over the window of |L'(y', x') - R'(y', x' - d)|, d = min_d + k, the
  window clipped to the image (pixels outside add nothing); where x' - d leaves the right
  image the term is ``worst`` (the largest prefiltered value + 1).
- texture: window sum of |L' - cap| (x-Sobel only).
- selection: first argmin; uniqueness and subpixel as described in params.py; invalid code
  (min_d - 1) * 16; optional left-right check by the diagonal search.
"""

from __future__ import annotations

import numpy as np

from hpec.kernels.bm.params import BMParams
from hpec.kernels.sgm._numpy import lr_check, right_winner, subpixel_offset16
from hpec.kernels.sgm.params import DISP_SCALE


def prefilter(img: np.ndarray, params: BMParams) -> np.ndarray:
    a = img.astype(np.int32)
    if params.prefilter == "none":
        return a
    p = np.pad(a, 1, mode="edge")
    h, w = a.shape
    sob = (p[0:h, 2:] + 2 * p[1 : h + 1, 2:] + p[2:, 2:]) - (p[0:h, 0:w] + 2 * p[1 : h + 1, 0:w] + p[2:, 0:w])
    cap = params.prefilter_cap
    return np.clip(sob, -cap, cap) + cap


def worst_term(params: BMParams, dtype) -> int:
    if params.prefilter == "xsobel":
        return 2 * params.prefilter_cap + 1
    return int(np.iinfo(dtype).max) + 1


def box_sum(a: np.ndarray, r: int) -> np.ndarray:
    """Sum over the (2r+1)^2 window clipped to the image, over the first two axes (int64 inside)."""
    h, w = a.shape[:2]
    ii = np.zeros((h + 1, w + 1) + a.shape[2:], np.int64)
    ii[1:, 1:] = a.cumsum(0, dtype=np.int64).cumsum(1)
    y0 = np.clip(np.arange(h) - r, 0, h)
    y1 = np.clip(np.arange(h) + r + 1, 0, h)
    x0 = np.clip(np.arange(w) - r, 0, w)
    x1 = np.clip(np.arange(w) + r + 1, 0, w)
    out = ii[y1][:, x1] - ii[y0][:, x1] - ii[y1][:, x0] + ii[y0][:, x0]
    return out.astype(np.int32)


def sad_volume(lp: np.ndarray, rp: np.ndarray, min_d: int, num_d: int, r: int, worst: int) -> np.ndarray:
    h, w = lp.shape
    vol = np.empty((h, w, num_d), np.int32)
    for k in range(num_d):
        d = min_d + k
        diff = np.full((h, w), worst, np.int32)
        lo, hi = max(0, d), min(w, w + d)
        if lo < hi:
            diff[:, lo:hi] = np.abs(lp[:, lo:hi] - rp[:, lo - d : hi - d])
        vol[:, :, k] = box_sum(diff, r)
    return vol


def texture(lp: np.ndarray, params: BMParams) -> np.ndarray:
    return box_sum(np.abs(lp - params.prefilter_cap), params.radius)


def select(vol: np.ndarray, tex: np.ndarray | None, min_d: int, params: BMParams):
    h, w, nd = vol.shape
    invalid = (min_d - 1) * DISP_SCALE
    k = vol.argmin(axis=2).astype(np.int32)
    best = np.take_along_axis(vol, k[..., None], 2)[..., 0].astype(np.int64)
    ok = np.ones((h, w), bool)
    if params.uniqueness_ratio > 0:
        thresh = best + (best * params.uniqueness_ratio) // 100
        ks = np.arange(nd)[None, None, :]
        away = (ks < (k - 1)[..., None]) | (ks > (k + 1)[..., None])
        ok &= ~np.any(away & (vol <= thresh[..., None]), axis=2)
    if tex is not None and params.texture_threshold > 0 and params.prefilter == "xsobel":
        ok &= tex >= params.texture_threshold
    disp16 = (min_d + k) * DISP_SCALE
    if params.subpixel:
        inner = (k > 0) & (k < nd - 1)
        sp = np.take_along_axis(vol, np.clip(k - 1, 0, nd - 1)[..., None], 2)[..., 0].astype(np.int64)
        sn = np.take_along_axis(vol, np.clip(k + 1, 0, nd - 1)[..., None], 2)[..., 0].astype(np.int64)
        disp16 = disp16 + np.where(inner, subpixel_offset16(sp, sn, best), 0)
    return np.where(ok, disp16, invalid).astype(np.int16), k


class BMPlan:
    def __init__(self, rt, shape, min_d: int, num_d: int, params: BMParams):
        self.shape, self.min_d, self.num_d, self.params = shape, min_d, num_d, params
        self.stages: dict[str, np.ndarray] = {}

    def upload(self, left: np.ndarray, right: np.ndarray) -> None:
        self.left, self.right = left, right
        self.worst = worst_term(self.params, left.dtype)

    def run(self) -> None:
        p, st = self.params, self.stages
        st["prefilter_left"] = lp = prefilter(self.left, p)
        st["prefilter_right"] = rp = prefilter(self.right, p)
        st["sad"] = sad_volume(lp, rp, self.min_d, self.num_d, p.radius, self.worst)
        st["texture"] = texture(lp, p)
        disp16, k = select(st["sad"], st["texture"], self.min_d, p)
        st["selected"] = disp16
        if p.lr_max_diff >= 0:
            st["right"] = right_winner(st["sad"], self.min_d)
            disp16 = lr_check(disp16, k, st["right"], self.min_d, p.lr_max_diff)
        st["disparity16"] = disp16

    def device_disparity(self):
        """The last run's int16 disparity where it was computed (not a copy)."""
        return self.stages["disparity16"]

    def fetch(self) -> np.ndarray:
        return self.stages["disparity16"].copy()

    def fetch_stage(self, name: str) -> np.ndarray:
        return self.stages[name].copy()
