"""Taichi SAD block matching (CPU: all hardware threads; CUDA). Same integer arithmetic as
_numpy.py: the window sums are running sums, first down the columns, then along the rows."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import functools

import numpy as np

from hpec.backends import TAICHI_CPU_TASK as TASK, import_taichi
from hpec.kernels import _taichi_host as host
from hpec.kernels.bm._numpy import worst_term
from hpec.kernels.bm.params import BMParams
from hpec.kernels.sgm import _taichi as sgm
from hpec.kernels.sgm.params import DISP_SCALE

ti = import_taichi()

BIG = 1 << 30
NONE = sgm.NONE  # above every window sum (int32)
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


@ti.func
def _column_texture(lp: ti.template(), tmp: ti.template(), x, r, cap, keep_old):
    """Running sums of |L' - cap| down column x (a pixel, or a 16-pixel group) over the clipped
    window; the destination read first (see the vec layout), kept where ``keep_old``."""
    h = lp.shape[0]
    acc = lp[0, x] * 0
    for yy in range(ti.min(r, h)):
        acc += ti.abs(lp[yy, x] - cap)
    for y in range(h):
        if y + r < h:
            acc += ti.abs(lp[y + r, x] - cap)
        if y - r - 1 >= 0:
            acc -= ti.abs(lp[y - r - 1, x] - cap)
        old = tmp[y, x]
        tmp[y, x] = ti.select(keep_old != 0, old, acc)


@ti.kernel
def _texture_cols(lp: _i32_2, tmp: _i32_2, r: ti.i32, cap: ti.i32):
    # the CPU's texture, pass 1: running sums of |L' - cap| down each column over the clipped window
    for t_ in range(lp.shape[1] * TASK):  # a column a block (see TASK)
        if t_ % TASK == 0:
            x = t_ // TASK
            _column_texture(lp, tmp, x, r, cap, 0)


@ti.func
def _column_sum(tmp: ti.template(), y, x, grouped: ti.template()):
    """Column x's sum in row y: ``tmp`` per pixel, or in 16-column groups."""
    v = 0
    if ti.static(grouped):
        v = tmp[y, x // VEC][x % VEC]
    else:
        v = tmp[y, x]
    return v


@ti.func
def _row_texture(tmp: ti.template(), tex: ti.template(), y, r, grouped: ti.template()):
    """Running sums of the column sums along row y over the clipped window; integer sums, so
    equal to _texture's."""
    w = tex.shape[1]
    acc = 0
    for xx in range(ti.min(r, w)):
        acc += _column_sum(tmp, y, xx, grouped)
    for x in range(w):
        if x + r < w:
            acc += _column_sum(tmp, y, x + r, grouped)
        if x - r - 1 >= 0:
            acc -= _column_sum(tmp, y, x - r - 1, grouped)
        tex[y, x] = acc


@ti.kernel
def _texture_rows(tmp: _i32_2, tex: _i32_2, r: ti.i32):
    # pass 2: running sums along each row
    for t_ in range(tex.shape[0] * TASK):  # a row a block (see TASK)
        if t_ % TASK == 0:
            _row_texture(tmp, tex, t_ // TASK, r, False)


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


# ------------------------------------------------------------------ the "vec" layout (CPU)
# As SGM's (hpec.kernels.sgm._taichi): 16 disparities a vector (int16 where every window sum
# fits), images as 16-pixel groups, every store's lane addresses computed first by reading the
# destination (``keep_old``, always 0). Fused: each band of rows keeps its column sums (one
# vector a pixel and chunk) and moves them down a row at a time; the window sums of a row
# exist only in a row scratch, and the selection reads them there (the volume is written only
# for the left-right check or when asked for).
VEC = sgm.VEC
TOP16 = sgm.TOP16


def window_dtype(params: BMParams, worst: int):
    """int16 when a row sum plus one more column (the running sum's high mark) stays below TOP16."""
    n = params.block_size
    return ti.i16 if n * (n + 1) * worst < TOP16 else ti.i32


@ti.kernel
def _prefilter_groups(img: sgm._vi32_2, out: sgm._vi32_2, cap: ti.i32, xsobel: ti.i32, keep_old: ti.i32):
    """_prefilter on 16-pixel groups (``img`` from sgm.grouped(): an edge copy either side)."""
    h, ng = out.shape[0], out.shape[1]
    for t_ in range(h * TASK):  # a row a block (see TASK)
        if t_ % TASK == 0:
            y = t_ // TASK
            for g in range(ng):
                v = img[y, g + 1]
                if xsobel != 0:
                    sob = ti.Vector([0] * VEC)
                    for wy in ti.static(range(3)):
                        yy = ti.min(ti.max(y + wy - 1, 0), h - 1)
                        a, b, e = img[yy, g], img[yy, g + 1], img[yy, g + 2]
                        row = [a[i] for i in ti.static(range(VEC))] + [b[i] for i in ti.static(range(VEC))] + \
                              [e[i] for i in ti.static(range(VEC))]
                        right = ti.Vector([row[VEC + 1 + lane] for lane in ti.static(range(VEC))])
                        left = ti.Vector([row[VEC - 1 + lane] for lane in ti.static(range(VEC))])
                        sob += (2 if ti.static(wy == 1) else 1) * (right - left)
                    v = ti.min(ti.max(sob, -cap), cap) + cap
                old = out[y, g]
                out[y, g] = ti.select(keep_old != 0, old, v)


@ti.kernel
def _texture_cols_groups(lp: sgm._vi32_2, tmp: sgm._vi32_2, r: ti.i32, cap: ti.i32, keep_old: ti.i32):
    """_texture_cols on 16-column groups."""
    for t_ in range(lp.shape[1] * TASK):  # a group of columns a block (see TASK)
        if t_ % TASK == 0:
            g = t_ // TASK
            _column_texture(lp, tmp, g, r, cap, keep_old)


@ti.kernel
def _texture_rows_groups(tmp: sgm._vi32_2, tex: _i32_2, r: ti.i32):
    """_texture_rows reading the grouped column sums."""
    for t_ in range(tex.shape[0] * TASK):  # a row a block (see TASK)
        if t_ % TASK == 0:
            _row_texture(tmp, tex, t_ // TASK, r, True)


@ti.func
def _abs(v):
    """|v| (Taichi's abs has no 16-bit integer form)."""
    return ti.max(v, -v)


@functools.lru_cache(maxsize=None)
def vec_kernel(sdt):
    """The fused window sums and selection with sums of dtype ``sdt`` (ti.i16 or ti.i32)."""
    top = TOP16 if sdt == ti.i16 else NONE
    _vs_3 = ti.types.ndarray(dtype=ti.types.vector(VEC, sdt), ndim=3)

    @ti.kernel
    def bands(lp: sgm._vi32_2, rp: sgm._vi32_2, tex: _i32_2, cb: _vs_3, row: _vs_3, sad: _vs_3, disp: _i16_2,
              kout: _i32_2, nd: ti.i32, min_d: ti.i32, min_d_groups: ti.i32, r: ti.i32, worst: ti.i32,
              band_rows: ti.i32, uniq: ti.i32, tex_thresh: ti.i32, subpixel: ti.i32, keep_old: ti.i32,
              store: ti.i32, nc: ti.template(), min_d_lanes: ti.template(), ragged: ti.template()):
        """Rows [b band_rows, (b + 1) band_rows) of band b, in order. ``cb[b, r + 1 + x, j]``:
        the column sums of pixel x (rows y - r .. y + r within the image), zero columns either
        side so that the row's running sum needs no bounds test; ``row[b, x, j]``: the row's
        window sums; ``sad``: the volume, written when ``store``."""
        h, w, ng = disp.shape[0], disp.shape[1], lp.shape[1]
        nb = cb.shape[0]
        # a band a block (see TASK). The column sums are read and stored, not `+=`: with the band
        # index from the block number Taichi keeps an ndarray `+=` atomic (256 atomic adds, 3-5x
        # slower); as a read and a store the kernel takes the single task's time on one thread
        for t_ in range(nb * TASK):
            if t_ % TASK == 0:
                b = t_ // TASK
                y0 = b * band_rows
                y1 = ti.min(h, y0 + band_rows)
                for x in range(w):  # a fresh band: the column sums from zero
                    for j in ti.static(range(nc)):
                        old = cb[b, r + 1 + x, j]
                        cb[b, r + 1 + x, j] = ti.select(keep_old != 0, old, ti.Vector([0] * VEC, sdt))
                for y in range(y0, y1):
                    passes = 1  # row y + r enters and row y - r - 1 leaves; a band's first row adds its whole window
                    if y == y0:
                        passes = ti.min(y0 + r + 1, h) - ti.max(y0 - r, 0)
                    for t in range(passes):
                        y_in = y + r
                        y_out = y - r - 1
                        if y == y0:
                            y_in = ti.max(y0 - r, 0) + t
                            y_out = -1
                        a_in = ti.cast(y_in < h, sdt)
                        a_out = ti.cast(y_out >= 0, sdt)
                        yi = ti.min(y_in, h - 1)
                        yo = ti.max(y_out, 0)
                        for g in range(ng):
                            if a_in == 0 and a_out == 0:
                                break
                            li = ti.cast(lp[yi, g], sdt)
                            lo = ti.cast(lp[yo, g], sdt)
                            for j in range(nc):  # a runtime loop: the shuffles depend on the pixel only (compile time)
                                base = g - j - min_d_groups  # the group of right column 16 base + o, o in [-32, 16)
                                ri = [ti.Vector([0] * VEC, sdt) for _ in ti.static(range(3))]
                                ro = [ti.Vector([0] * VEC, sdt) for _ in ti.static(range(3))]
                                for q in ti.static(range(3)):
                                    if 0 <= base - 2 + q < ng:
                                        ri[q] = ti.cast(rp[yi, base - 2 + q], sdt)
                                        ro[q] = ti.cast(rp[yo, base - 2 + q], sdt)
                                ci = [ri[q][lane] for q in ti.static(range(3)) for lane in ti.static(range(VEC))]
                                co = [ro[q][lane] for q in ti.static(range(3)) for lane in ti.static(range(VEC))]
                                for i in ti.static(range(VEC)):
                                    x = g * VEC + i
                                    if x < w:
                                        o = ti.static([i - min_d_lanes - lane for lane in range(VEC)])
                                        xr = ti.Vector([VEC * base + o[lane] for lane in ti.static(range(VEC))])
                                        inside = (xr >= 0) & (xr < w)
                                        wv = ti.cast(worst, sdt)
                                        rin = ti.Vector([ci[2 * VEC + o[lane]] for lane in ti.static(range(VEC))], sdt)
                                        rout = ti.Vector([co[2 * VEC + o[lane]] for lane in ti.static(range(VEC))], sdt)
                                        t_in = ti.select(inside, _abs(li[i] - rin), wv)
                                        t_out = ti.select(inside, _abs(lo[i] - rout), wv)
                                        cb[b, r + 1 + x, j] = cb[b, r + 1 + x, j] + (a_in * t_in - a_out * t_out)
                    # the row's window sums: a running sum over the column sums (zero outside the image)
                    acc = [ti.Vector([0] * VEC, sdt) for _ in ti.static(range(nc))]
                    for x in range(r):  # columns 0 .. r - 1: pixel -1's window
                        for j in ti.static(range(nc)):
                            acc[j] += cb[b, r + 1 + x, j]
                    for x in range(w):
                        for j in ti.static(range(nc)):
                            acc[j] += cb[b, 2 * r + 1 + x, j] - cb[b, x, j]
                            old = row[b, x, j]
                            row[b, x, j] = ti.select(keep_old != 0, old, acc[j])
                            if store != 0:
                                old_s = sad[y, x, j]
                                sad[y, x, j] = ti.select(keep_old != 0, old_s, acc[j])
                    # the selection, as _select
                    for x in range(w):
                        best, kb = sgm.first_minimum(row, b, x, nd, top, sdt, nc, ragged)
                        best64 = ti.cast(best, ti.i64)
                        ok = tex[y, x] >= tex_thresh
                        if uniq > 0:
                            thresh = best64 + (best64 * uniq) // 100
                            second = sgm.second_minimum(row, b, x, kb, nd, top, sdt, nc, ragged)  # away from kb +-1
                            if second != top and ti.cast(second, ti.i64) <= thresh:  # every real sum is below top
                                ok = False
                        d16 = (min_d + kb) * DISP_SCALE
                        if subpixel != 0 and 0 < kb < nd - 1:
                            sp = ti.cast(row[b, x, (kb - 1) // VEC][(kb - 1) % VEC], ti.i32)
                            sn = ti.cast(row[b, x, (kb + 1) // VEC][(kb + 1) % VEC], ti.i32)
                            d16 += sgm.subpixel_offset16(sp, sn, ti.cast(best, ti.i32))
                        if not ok:
                            d16 = (min_d - 1) * DISP_SCALE
                        disp[y, x] = ti.cast(d16, ti.i16)
                        kout[y, x] = kb

    return bands


class BMPlan:
    """Device buffers for one image size and disparity range. ``layout``: ``"scalar"`` (a
    volume of column sums, then one of window sums, then the selection), ``"vec"`` (CPU only,
    at most 256 disparities: the fused bands above) or ``"auto"``: vec on the CPU where it
    fits, scalar otherwise."""

    def __init__(self, rt, shape, min_d: int, num_d: int, params: BMParams, layout: str = "auto"):
        h, w = shape
        fits = num_d <= sgm.MAX_VEC_CHUNKS * VEC
        if layout == "auto":
            layout = "vec" if not rt.is_cuda and fits else "scalar"
        if layout not in ("scalar", "vec"):
            raise ValueError(f"layout must be 'auto', 'scalar' or 'vec', got {layout!r}")
        if layout == "vec" and rt.is_cuda:
            raise ValueError("the vec layout is for the CPU (LLVM's SSE vectoriser): on CUDA use 'scalar'")
        if layout == "vec" and not fits:
            raise ValueError(f"the vec layout takes at most {sgm.MAX_VEC_CHUNKS * VEC} disparities, got {num_d}")
        self.layout, self.vec = layout, layout == "vec"
        self.shape, self.min_d, self.num_d, self.params = shape, min_d, num_d, params
        mk = lambda dt, shp: ti.ndarray(dt, shape=shp)  # noqa: E731
        self.tex, self.k, self.dr = mk(ti.i32, (h, w)), mk(ti.i32, (h, w)), mk(ti.i32, (h, w))
        self.sel, self.chk = mk(ti.i16, (h, w)), mk(ti.i16, (h, w))
        if self.vec:
            ng = -(-w // VEC)
            self.chunks = -(-num_d // VEC)
            v32 = ti.types.vector(VEC, ti.i32)
            self.left16, self.right16 = mk(v32, (h, ng + 2)), mk(v32, (h, ng + 2))
            self.lp16, self.rp16, self.tmp16 = mk(v32, (h, ng)), mk(v32, (h, ng)), mk(v32, (h, ng))
            # bands of rows, two a thread (each band's first window is summed whole), a band a block
            bands = max(1, min(h, 2 * (rt.threads or 1)))
            self.band_rows = -(-h // bands)
            self.bands = -(-h // self.band_rows)
            self._sdt = None
            return
        self.left, self.right, self.lp, self.rp = (mk(ti.i32, (h, w)) for _ in range(4))
        self.cs, self.sad = mk(ti.i32, (h, w, num_d)), mk(ti.i32, (h, w, num_d))
        # texture: separable running sums on the CPU (441 terms a pixel for a 21x21 window
        # otherwise); on a GPU the per-pixel window, whose threads do not walk a whole column
        self.separable = not rt.is_cuda
        self.tmp = mk(ti.i32, (h, w)) if self.separable else None

    def _vec_buffers(self, sdt) -> None:
        """The band scratch and the volume for window sums of dtype ``sdt`` (known at upload)."""
        if self._sdt == sdt:
            return
        (h, w), r, nc = self.shape, self.params.radius, self.chunks
        vs = ti.types.vector(VEC, sdt)
        self._sdt, self._bands_kernel = sdt, vec_kernel(sdt)
        self.cb = ti.ndarray(vs, shape=(self.bands, w + 2 * r + 2, nc))  # zero columns either side
        self.row = ti.ndarray(vs, shape=(self.bands, w, nc))
        self.vol = ti.ndarray(vs, shape=(h, w, nc)) if self.params.lr_max_diff >= 0 else None
        self._no_vol = ti.ndarray(vs, shape=(1, 1, nc))

    def upload(self, left: np.ndarray, right: np.ndarray) -> None:
        self.worst = worst_term(self.params, left.dtype)
        if self.vec:
            self._vec_buffers(window_dtype(self.params, self.worst))
            self.left16.from_numpy(sgm.grouped(left))
            self.right16.from_numpy(sgm.grouped(right))
            return
        host.from_numpy(self.left, left)
        host.from_numpy(self.right, right)

    def _run_vec(self, vol) -> None:
        p, nd = self.params, self.num_d
        xs = int(p.prefilter == "xsobel")
        _prefilter_groups(self.left16, self.lp16, p.prefilter_cap, xs, 0)
        _prefilter_groups(self.right16, self.rp16, p.prefilter_cap, xs, 0)
        _texture_cols_groups(self.lp16, self.tmp16, p.radius, p.prefilter_cap, 0)
        _texture_rows_groups(self.tmp16, self.tex, p.radius)
        tex_thresh = p.texture_threshold if xs else 0
        self._bands_kernel(self.lp16, self.rp16, self.tex, self.cb, self.row, self._no_vol if vol is None else vol,
                           self.sel, self.k, nd, self.min_d, self.min_d // VEC, p.radius, self.worst, self.band_rows,
                           p.uniqueness_ratio, tex_thresh, int(p.subpixel), 0, int(vol is not None), self.chunks,
                           self.min_d % VEC, nd % VEC != 0)
        self._last = self.sel
        if p.lr_max_diff >= 0:
            top = TOP16 if self._sdt == ti.i16 else NONE
            sgm.vec_right_winner(self._sdt, top)(vol, self.dr, nd, self.min_d, self.chunks, nd % VEC != 0)
            sgm._lr_check(self.sel, self.chk, self.k, self.dr, self.min_d, p.lr_max_diff)
            self._last = self.chk

    def run(self) -> None:
        if self.vec:
            self._run_vec(self.vol)
            return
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
        return host.to_numpy(self._last)

    def fetch_stage(self, name: str) -> np.ndarray:
        if not self.vec:
            table = {"prefilter_left": self.lp, "prefilter_right": self.rp, "sad": self.sad, "texture": self.tex,
                     "selected": self.sel, "right": self.dr, "disparity16": self._last}
            return table[name].to_numpy()
        h, w = self.shape
        if name in ("prefilter_left", "prefilter_right"):  # (h, groups, 16) -> (h, w)
            a = (self.lp16 if name == "prefilter_left" else self.rp16).to_numpy()
            return np.ascontiguousarray(a.reshape(h, -1)[:, :w])
        if name == "sad":  # the volume: kept for the left-right check, else the bands run again writing it
            vol = self.vol
            if vol is None:
                vol = ti.ndarray(ti.types.vector(VEC, self._sdt), shape=(h, w, self.chunks))
                self._run_vec(vol)
            return np.ascontiguousarray(vol.to_numpy().reshape(h, w, -1)[:, :, :self.num_d], dtype=np.int32)
        table = {"texture": self.tex, "selected": self.sel, "right": self.dr, "disparity16": self._last}
        return table[name].to_numpy()
