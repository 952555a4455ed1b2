"""Warp SAD block matching (CPU: one thread; CUDA). Same integer arithmetic as _numpy.py: the
window sums are running sums, first down the columns, then along the rows."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels.bm._numpy import worst_term
from hpec.kernels.bm.params import BMParams
from hpec.kernels.sgm import _warp as sgm
from hpec.kernels.sgm.params import DISP_SCALE

wp = import_warp()

BIG = wp.constant(1 << 30)
SCALE = wp.constant(DISP_SCALE)
_i32_2 = wp.array2d(dtype=wp.int32)
_i32_3 = wp.array3d(dtype=wp.int32)


@wp.kernel
def _prefilter(img: _i32_2, out: _i32_2, cap: int, xsobel: int):
    y, x = wp.tid()
    h = img.shape[0]
    w = img.shape[1]
    v = img[y, x]
    if xsobel != 0:
        ym = wp.max(y - 1, 0)
        yp = wp.min(y + 1, h - 1)
        xm = wp.max(x - 1, 0)
        xp = wp.min(x + 1, w - 1)
        sob = (img[ym, xp] + 2 * img[y, xp] + img[yp, xp]) - (img[ym, xm] + 2 * img[y, xm] + img[yp, xm])
        v = wp.min(wp.max(sob, -cap), cap) + cap
    out[y, x] = v


@wp.func
def _term(lp: _i32_2, rp: _i32_2, y: int, x: int, d: int, worst: int):
    w = lp.shape[1]
    v = worst
    if x - d >= 0 and x - d < w:
        v = wp.abs(lp[y, x] - rp[y, x - d])
    return v


@wp.kernel
def _colsum(lp: _i32_2, rp: _i32_2, cs: _i32_3, min_d: int, r: int, worst: int):
    x, k = wp.tid()
    h = cs.shape[0]
    d = min_d + k
    acc = int(0)
    for yy in range(wp.min(r + 1, h)):
        acc = acc + _term(lp, rp, yy, x, d, worst)
    for y in range(h):
        cs[y, x, k] = acc
        if y + r + 1 < h:
            acc = acc + _term(lp, rp, y + r + 1, x, d, worst)
        if y - r >= 0:
            acc = acc - _term(lp, rp, y - r, x, d, worst)


@wp.kernel
def _rowsum(cs: _i32_3, sad: _i32_3, r: int):
    y, k = wp.tid()
    w = cs.shape[1]
    acc = int(0)
    for xx in range(wp.min(r + 1, w)):
        acc = acc + cs[y, xx, k]
    for x in range(w):
        sad[y, x, k] = acc
        if x + r + 1 < w:
            acc = acc + cs[y, x + r + 1, k]
        if x - r >= 0:
            acc = acc - cs[y, x - r, k]


@wp.kernel
def _texture(lp: _i32_2, tex: _i32_2, r: int, cap: int):
    y, x = wp.tid()
    h = lp.shape[0]
    w = lp.shape[1]
    acc = int(0)
    for yy in range(wp.max(y - r, 0), wp.min(y + r + 1, h)):
        for xx in range(wp.max(x - r, 0), wp.min(x + r + 1, w)):
            acc = acc + wp.abs(lp[yy, xx] - cap)
    tex[y, x] = acc


@wp.kernel
def _texture_cols(lp: _i32_2, tmp: _i32_2, r: int, cap: int):
    # the CPU's texture, pass 1: running sums of |L' - cap| down each column over the clipped window
    x = wp.tid()
    h = lp.shape[0]
    acc = int(0)
    for yy in range(wp.min(r, h)):
        acc = acc + wp.abs(lp[yy, x] - cap)
    for y in range(h):
        if y + r < h:
            acc = acc + wp.abs(lp[y + r, x] - cap)
        if y - r - 1 >= 0:
            acc = acc - wp.abs(lp[y - r - 1, x] - cap)
        tmp[y, x] = acc


@wp.kernel
def _texture_rows(tmp: _i32_2, tex: _i32_2, r: int):
    # pass 2: running sums along each row; integer sums, so equal to _texture's
    y = wp.tid()
    w = tmp.shape[1]
    acc = int(0)
    for xx in range(wp.min(r, w)):
        acc = acc + tmp[y, xx]
    for x in range(w):
        if x + r < w:
            acc = acc + tmp[y, x + r]
        if x - r - 1 >= 0:
            acc = acc - tmp[y, x - r - 1]
        tex[y, x] = acc


@wp.kernel
def _select(sad: _i32_3, tex: _i32_2, disp: wp.array2d(dtype=wp.int16), kout: _i32_2, min_d: int, uniq: int,
            tex_thresh: int, subpixel: int):
    y, x = wp.tid()
    nd = sad.shape[2]
    # Start from k = 0, not a sentinel: unfiltered uint16 windows can sum past any sentinel.
    best = sad[y, x, 0]
    kb = int(0)
    for k in range(1, nd):
        v = sad[y, x, k]
        if v < best:
            best = v
            kb = k
    ok = tex[y, x] >= tex_thresh
    if uniq > 0:
        thresh = wp.int64(best) + (wp.int64(best) * wp.int64(uniq)) // wp.int64(100)
        for k in range(nd):
            if (k < kb - 1 or k > kb + 1) and wp.int64(sad[y, x, k]) <= thresh:
                ok = False
    d16 = (min_d + kb) * SCALE
    if subpixel != 0 and kb > 0 and kb < nd - 1:
        d16 = d16 + sgm.subpixel_offset16(sad[y, x, kb - 1], sad[y, x, kb + 1], best)
    if not ok:
        d16 = (min_d - 1) * SCALE
    disp[y, x] = wp.int16(d16)
    kout[y, x] = kb


class BMPlan:
    def __init__(self, rt, shape, min_d: int, num_d: int, params: BMParams):
        h, w = shape
        dev = rt.device
        self.dev, self.shape, self.min_d, self.num_d, self.params = dev, shape, min_d, num_d, params
        z = lambda shp, dt: wp.zeros(shp, dtype=dt, device=dev)  # noqa: E731
        self.left, self.right, self.lp, self.rp = (z((h, w), wp.int32) for _ in range(4))
        self.cs, self.sad = z((h, w, num_d), wp.int32), z((h, w, num_d), wp.int32)
        self.tex, self.k, self.dr = z((h, w), wp.int32), z((h, w), wp.int32), z((h, w), wp.int32)
        # texture: separable running sums on the CPU (441 terms a pixel for a 21x21 window
        # otherwise); on a GPU the per-pixel window, whose threads do not walk a whole column
        self.separable = not rt.is_cuda
        self.tmp = z((h, w), wp.int32) if self.separable else None
        self.sel, self.chk = z((h, w), wp.int16), z((h, w), wp.int16)

    def upload(self, left: np.ndarray, right: np.ndarray) -> None:
        self.worst = worst_term(self.params, left.dtype)
        wp.copy(self.left, wp.array(left.astype(np.int32), dtype=wp.int32, device=self.dev))
        wp.copy(self.right, wp.array(right.astype(np.int32), dtype=wp.int32, device=self.dev))

    def run(self) -> None:
        p, dev = self.params, self.dev
        h, w = self.shape
        xs = int(p.prefilter == "xsobel")
        wp.launch(_prefilter, dim=(h, w), inputs=[self.left, self.lp, p.prefilter_cap, xs], device=dev)
        wp.launch(_prefilter, dim=(h, w), inputs=[self.right, self.rp, p.prefilter_cap, xs], device=dev)
        wp.launch(_colsum, dim=(w, self.num_d), inputs=[self.lp, self.rp, self.cs, self.min_d, p.radius, self.worst], device=dev)
        wp.launch(_rowsum, dim=(h, self.num_d), inputs=[self.cs, self.sad, p.radius], device=dev)
        if self.separable:
            wp.launch(_texture_cols, dim=w, inputs=[self.lp, self.tmp, p.radius, p.prefilter_cap], device=dev)
            wp.launch(_texture_rows, dim=h, inputs=[self.tmp, self.tex, p.radius], device=dev)
        else:
            wp.launch(_texture, dim=(h, w), inputs=[self.lp, self.tex, p.radius, p.prefilter_cap], device=dev)
        tex_thresh = p.texture_threshold if xs else 0
        wp.launch(_select, dim=(h, w), inputs=[self.sad, self.tex, self.sel, self.k, self.min_d, p.uniqueness_ratio,
                                               tex_thresh, int(p.subpixel)], device=dev)
        self._last = self.sel
        if p.lr_max_diff >= 0:
            wp.launch(sgm._right_winner, dim=(h, w), inputs=[self.sad, self.dr, self.min_d], device=dev)
            wp.launch(sgm._lr_check, dim=(h, w), inputs=[self.sel, self.chk, self.k, self.dr, self.min_d, p.lr_max_diff],
                      device=dev)
            self._last = self.chk

    def device_disparity(self):
        """The last run's int16 disparity where it was computed (not a copy)."""
        return self._last

    def fetch(self) -> np.ndarray:
        return self._last.numpy()

    def fetch_stage(self, name: str) -> np.ndarray:
        table = {"prefilter_left": self.lp, "prefilter_right": self.rp, "sad": self.sad, "texture": self.tex,
                 "selected": self.sel, "right": self.dr, "disparity16": self._last}
        return table[name].numpy()
