"""Taichi SAD block matching (CPU: all hardware threads; CUDA). Same integer arithmetic as
_numpy.py: the window sums are running sums, first down the columns, then along the rows."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels.bm._numpy import worst_term
from hpec.kernels.bm.params import BMParams
from hpec.kernels.sgm import _taichi as sgm
from hpec.kernels.sgm.params import DISP_SCALE

ti = import_taichi()

BIG = 1 << 30
_i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
_i32_3 = ti.types.ndarray(dtype=ti.i32, ndim=3)
_i16_2 = ti.types.ndarray(dtype=ti.i16, ndim=2)


@ti.kernel
def _prefilter(img: _i32_2, out: _i32_2, cap: ti.i32, xsobel: ti.i32):
    h, w = img.shape[0], img.shape[1]
    for y, x in ti.ndrange(h, w):
        v = img[y, x]
        if xsobel != 0:
            ym, yp = ti.max(y - 1, 0), ti.min(y + 1, h - 1)
            xm, xp = ti.max(x - 1, 0), ti.min(x + 1, w - 1)
            sob = (img[ym, xp] + 2 * img[y, xp] + img[yp, xp]) - (img[ym, xm] + 2 * img[y, xm] + img[yp, xm])
            v = ti.min(ti.max(sob, -cap), cap) + cap
        out[y, x] = v


@ti.func
def _term(lp: ti.template(), rp: ti.template(), y, x, d, worst):
    w = lp.shape[1]
    v = worst
    if 0 <= x - d < w:
        v = ti.abs(lp[y, x] - rp[y, x - d])
    return v


@ti.kernel
def _colsum(lp: _i32_2, rp: _i32_2, cs: _i32_3, min_d: ti.i32, r: ti.i32, worst: ti.i32):
    h, w, nd = cs.shape[0], cs.shape[1], cs.shape[2]
    for x, k in ti.ndrange(w, nd):
        d = min_d + k
        acc = 0
        for yy in range(ti.min(r + 1, h)):
            acc += _term(lp, rp, yy, x, d, worst)
        for y in range(h):
            cs[y, x, k] = acc
            if y + r + 1 < h:
                acc += _term(lp, rp, y + r + 1, x, d, worst)
            if y - r >= 0:
                acc -= _term(lp, rp, y - r, x, d, worst)


@ti.kernel
def _rowsum(cs: _i32_3, sad: _i32_3, r: ti.i32):
    h, w, nd = cs.shape[0], cs.shape[1], cs.shape[2]
    for y, k in ti.ndrange(h, nd):
        acc = 0
        for xx in range(ti.min(r + 1, w)):
            acc += cs[y, xx, k]
        for x in range(w):
            sad[y, x, k] = acc
            if x + r + 1 < w:
                acc += cs[y, x + r + 1, k]
            if x - r >= 0:
                acc -= cs[y, x - r, k]


@ti.kernel
def _texture(lp: _i32_2, tex: _i32_2, r: ti.i32, cap: ti.i32):
    h, w = lp.shape[0], lp.shape[1]
    for y, x in ti.ndrange(h, w):
        acc = 0
        for yy in range(ti.max(y - r, 0), ti.min(y + r + 1, h)):
            for xx in range(ti.max(x - r, 0), ti.min(x + r + 1, w)):
                acc += ti.abs(lp[yy, xx] - cap)
        tex[y, x] = acc


@ti.kernel
def _texture_cols(lp: _i32_2, tmp: _i32_2, r: ti.i32, cap: ti.i32):
    # the CPU's texture, pass 1: running sums of |L' - cap| down each column over the clipped window
    h, w = lp.shape[0], lp.shape[1]
    for x in range(w):
        acc = 0
        for yy in range(ti.min(r, h)):
            acc += ti.abs(lp[yy, x] - cap)
        for y in range(h):
            if y + r < h:
                acc += ti.abs(lp[y + r, x] - cap)
            if y - r - 1 >= 0:
                acc -= ti.abs(lp[y - r - 1, x] - cap)
            tmp[y, x] = acc


@ti.kernel
def _texture_rows(tmp: _i32_2, tex: _i32_2, r: ti.i32):
    # pass 2: running sums along each row; integer sums, so equal to _texture's
    h, w = tmp.shape[0], tmp.shape[1]
    for y in range(h):
        acc = 0
        for xx in range(ti.min(r, w)):
            acc += tmp[y, xx]
        for x in range(w):
            if x + r < w:
                acc += tmp[y, x + r]
            if x - r - 1 >= 0:
                acc -= tmp[y, x - r - 1]
            tex[y, x] = acc


@ti.kernel
def _select(sad: _i32_3, tex: _i32_2, disp: _i16_2, kout: _i32_2, min_d: ti.i32, uniq: ti.i32,
            tex_thresh: ti.i32, subpixel: ti.i32):
    h, w, nd = sad.shape[0], sad.shape[1], sad.shape[2]
    for y, x in ti.ndrange(h, w):
        # Start from k = 0, not a sentinel: unfiltered uint16 windows can sum past any sentinel.
        best = sad[y, x, 0]
        kb = 0
        for k in range(1, nd):
            v = sad[y, x, k]
            if v < best:
                best = v
                kb = k
        ok = tex[y, x] >= tex_thresh
        if uniq > 0:
            thresh = ti.cast(best, ti.i64) + (ti.cast(best, ti.i64) * uniq) // 100
            for k in range(nd):
                if (k < kb - 1 or k > kb + 1) and ti.cast(sad[y, x, k], ti.i64) <= thresh:
                    ok = False
        d16 = (min_d + kb) * DISP_SCALE
        if subpixel != 0 and 0 < kb < nd - 1:
            d16 += sgm.subpixel_offset16(sad[y, x, kb - 1], sad[y, x, kb + 1], best)
        if not ok:
            d16 = (min_d - 1) * DISP_SCALE
        disp[y, x] = ti.cast(d16, ti.i16)
        kout[y, x] = kb


class BMPlan:
    def __init__(self, rt, shape, min_d: int, num_d: int, params: BMParams):
        h, w = shape
        self.shape, self.min_d, self.num_d, self.params = shape, min_d, num_d, params
        mk = lambda dt, shp: ti.ndarray(dt, shape=shp)  # noqa: E731
        self.left, self.right, self.lp, self.rp = (mk(ti.i32, (h, w)) for _ in range(4))
        self.cs, self.sad = mk(ti.i32, (h, w, num_d)), mk(ti.i32, (h, w, num_d))
        self.tex, self.k, self.dr = mk(ti.i32, (h, w)), mk(ti.i32, (h, w)), mk(ti.i32, (h, w))
        # texture: separable running sums on the CPU (441 terms a pixel for a 21x21 window
        # otherwise); on a GPU the per-pixel window, whose threads do not walk a whole column
        self.separable = not rt.is_cuda
        self.tmp = mk(ti.i32, (h, w)) if self.separable else None
        self.sel, self.chk = mk(ti.i16, (h, w)), mk(ti.i16, (h, w))

    def upload(self, left: np.ndarray, right: np.ndarray) -> None:
        self.worst = worst_term(self.params, left.dtype)
        self.left.from_numpy(left.astype(np.int32))
        self.right.from_numpy(right.astype(np.int32))

    def run(self) -> None:
        p = self.params
        xs = int(p.prefilter == "xsobel")
        _prefilter(self.left, self.lp, p.prefilter_cap, xs)
        _prefilter(self.right, self.rp, p.prefilter_cap, xs)
        _colsum(self.lp, self.rp, self.cs, self.min_d, p.radius, self.worst)
        _rowsum(self.cs, self.sad, p.radius)
        if self.separable:
            _texture_cols(self.lp, self.tmp, p.radius, p.prefilter_cap)
            _texture_rows(self.tmp, self.tex, p.radius)
        else:
            _texture(self.lp, self.tex, p.radius, p.prefilter_cap)
        tex_thresh = p.texture_threshold if xs else 0
        _select(self.sad, self.tex, self.sel, self.k, self.min_d, p.uniqueness_ratio, tex_thresh, int(p.subpixel))
        self._last = self.sel
        if p.lr_max_diff >= 0:
            sgm._right_winner(self.sad, self.dr, self.min_d)
            sgm._lr_check(self.sel, self.chk, self.k, self.dr, self.min_d, p.lr_max_diff)
            self._last = self.chk

    def device_disparity(self):
        """The last run's int16 disparity where it was computed (not a copy)."""
        return self._last

    def fetch(self) -> np.ndarray:
        return self._last.to_numpy()

    def fetch_stage(self, name: str) -> np.ndarray:
        table = {"prefilter_left": self.lp, "prefilter_right": self.rp, "sad": self.sad, "texture": self.tex,
                 "selected": self.sel, "right": self.dr, "disparity16": self._last}
        return table[name].to_numpy()
