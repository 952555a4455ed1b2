"""Taichi SGM stages (CPU: all hardware threads; CUDA). Same integer arithmetic as _numpy.py.

Parallelism: census, cost, selection and median per pixel; aggregation per path line (each
line walked serially, its previous costs in a scratch row) or, on CUDA, a block per line and a
lane per disparity (the previous costs in block-shared memory, their minimum by a shared-memory
tree reduction), as Warp's tiled kernel. On the CPU the default ("vec") stores the cost and
summed volumes as 16-disparity vectors and the census images and codes as 16-pixel groups,
which LLVM turns into SSE code (see the "vec" layout below).
"""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import functools

import numpy as np

from hpec.backends import TAICHI_CPU_TASK as TASK, import_taichi
from hpec.kernels import _taichi_host as host
from hpec.kernels.sgm._lines import all_path_lines, path_starts
from hpec.kernels.sgm.params import DISP_SCALE, PATHS, SGMParams

ti = import_taichi()

BIG = 1 << 28
NONE = 2**31 - 1  # "no cell" in the right winner: above any int32 sum (BM's can pass BIG)
_i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
_i32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
_i16_2 = ti.types.ndarray(dtype=ti.i16, ndim=2)
_u64_2 = ti.types.ndarray(dtype=ti.u64, ndim=2)
_u8_3 = ti.types.ndarray(dtype=ti.u8, ndim=3)
_i32_3 = ti.types.ndarray(dtype=ti.i32, ndim=3)


@ti.kernel
def _census(img: _i32_2, out: _u64_2, rx: ti.i32, ry: ti.i32):
    h, w = img.shape[0], img.shape[1]
    for y, x in ti.ndrange(h, w):
        c = img[y, x]
        code = ti.u64(0)
        for dy in range(-ry, ry + 1):
            for dx in range(-rx, rx + 1):
                if dy != 0 or dx != 0:
                    yy = ti.min(ti.max(y + dy, 0), h - 1)
                    xx = ti.min(ti.max(x + dx, 0), w - 1)
                    code = (code << ti.u64(1)) | ti.cast(img[yy, xx] < c, ti.u64)
        out[y, x] = code


@ti.kernel
def _cost_cells(cl: _u64_2, cr: _u64_2, cost: _u8_3, min_d: ti.i32, bits: ti.i32):
    """A thread per cell (for GPUs: neighbouring threads write neighbouring bytes)."""
    h, w, nd = cost.shape[0], cost.shape[1], cost.shape[2]
    for y, x, k in ti.ndrange(h, w, nd):
        xr = x - (min_d + k)
        v = bits
        if 0 <= xr < w:
            v = ti.cast(ti.math.popcnt(cl[y, x] ^ cr[y, xr]), ti.i32)
        cost[y, x, k] = ti.cast(v, ti.u8)


@ti.func
def _census_value(c, cr: ti.template(), y, xr, bits):
    """Hamming cost of the left code ``c`` against the right view's code at column ``xr``
    (``bits``, the worst, where xr leaves the image)."""
    v = bits
    if 0 <= xr < cr.shape[1]:
        v = ti.cast(ti.math.popcnt(c ^ cr[y, xr]), ti.i32)
    return v


@ti.kernel
def _cost(cl: _u64_2, cr: _u64_2, cost: _u8_3, min_d: ti.i32, bits: ti.i32):
    """A thread per pixel, disparities serial (for CPUs: no index division per cell; 3-4x
    faster than _cost_cells on the 2-core VM, Motorcycle at 64 disparities)."""
    h, w, nd = cost.shape[0], cost.shape[1], cost.shape[2]
    for y, x in ti.ndrange(h, w):
        c = cl[y, x]
        for k in range(nd):
            cost[y, x, k] = ti.cast(_census_value(c, cr, y, x - (min_d + k), bits), ti.u8)


@ti.func
def _half_range(img: ti.template(), y, x):
    """Doubled min and max of a pixel and its half-way neighbours (BT), border replicated."""
    w = img.shape[1]
    c = img[y, x]
    a = c + img[y, ti.max(x - 1, 0)]
    b = c + img[y, ti.min(x + 1, w - 1)]
    return ti.min(ti.min(2 * c, a), b), ti.max(ti.max(2 * c, a), b)


@ti.func
def _intensity_value(left: ti.template(), right: ti.template(), y, x, xr, bt):
    """Absolute difference (bt == 0) or Birchfield-Tomasi cost of left (y, x) against right
    (y, xr), capped at 255 (the worst, where xr leaves the image)."""
    v = 255
    if 0 <= xr < left.shape[1]:
        il = left[y, x]
        ir = right[y, xr]
        if bt == 0:
            v = ti.abs(il - ir)
        else:
            rmin, rmax = _half_range(right, y, xr)
            lmin, lmax = _half_range(left, y, x)
            d_lr = ti.max(0, ti.max(2 * il - rmax, rmin - 2 * il))
            d_rl = ti.max(0, ti.max(2 * ir - lmax, lmin - 2 * ir))
            v = (ti.min(d_lr, d_rl) + 1) // 2
        v = ti.min(v, 255)
    return v


@ti.kernel
def _intensity_cost(left: _i32_2, right: _i32_2, cost: _u8_3, min_d: ti.i32, bt: ti.i32):
    h, w, nd = cost.shape[0], cost.shape[1], cost.shape[2]
    for y, x, k in ti.ndrange(h, w, nd):
        cost[y, x, k] = ti.cast(_intensity_value(left, right, y, x, x - (min_d + k), bt), ti.u8)


@ti.func
def _step_p2(img: ti.template(), y, x, py, px, p1, p2, adaptive):
    """P2 for the step from (py, px) to (y, x): divided by the intensity step when adaptive."""
    p2e = p2
    if adaptive != 0:
        p2e = ti.max(p1, p2 // ti.max(ti.abs(img[y, x] - img[py, px]), 1))
    return p2e


@ti.kernel
def _aggregate(
    cost: _u8_3, img: _i32_2, s: _i32_3, buf: _i32_2, ys: _i32_1, xs: _i32_1,
    dy: ti.i32, dx: ti.i32, p1: ti.i32, p2: ti.i32, adaptive: ti.i32, accumulate: ti.i32,
):
    h, w, nd = cost.shape[0], cost.shape[1], cost.shape[2]
    for i in range(ys.shape[0]):
        y = ys[i]
        x = xs[i]
        minp = 0
        for k in range(nd):  # the path starts here: L = C
            v = ti.cast(cost[y, x, k], ti.i32)
            buf[i, k] = v
            s[y, x, k] = v + accumulate * s[y, x, k]
            minp = v if k == 0 else ti.min(minp, v)
        py, px = y, x  # the step: from (py, px) to (y, x)
        y, x = y + dy, x + dx
        while 0 <= y < h and 0 <= x < w:
            p2e = _step_p2(img, y, x, py, px, p1, p2, adaptive)
            prev_dm1 = BIG  # L(q, k - 1) before this pixel overwrote it
            new_min = BIG
            for k in range(nd):
                lp = buf[i, k]
                lnext = BIG
                if k + 1 < nd:
                    lnext = buf[i, k + 1]
                cand = ti.min(ti.min(lp, prev_dm1 + p1), ti.min(lnext + p1, minp + p2e))
                v = ti.cast(cost[y, x, k], ti.i32) + cand - minp
                prev_dm1 = lp
                buf[i, k] = v
                # Plain read-add-write: `+=` on a global is atomic in Taichi (1.6x slower here),
                # and no other line of this direction touches (y, x).
                s[y, x, k] = v + accumulate * s[y, x, k]
                new_min = ti.min(new_min, v)
            minp = new_min
            py, px = y, x  # the step: from (py, px) to (y, x)
            y, x = y + dy, x + dx


MAX_TILE_LANES = 1024
_TILED: dict = {}


def _tiled_aggregate(lanes: int):
    """Aggregation with a CUDA block of ``lanes`` (a power of two >= nd) per path line, a lane
    per disparity (lanes >= nd idle). Every lane of a block walks the same line, so all reach
    each barrier together. Same arithmetic as ``_aggregate``; Taichi has block-shared arrays on
    CUDA only."""
    if lanes in _TILED:
        return _TILED[lanes]

    @ti.kernel
    def agg(cost: _u8_3, img: _i32_2, s: _i32_3, ys: _i32_1, xs: _i32_1, dy: ti.i32, dx: ti.i32, p1: ti.i32,
            p2: ti.i32, adaptive: ti.i32, accumulate: ti.i32):
        h, w, nd = cost.shape[0], cost.shape[1], cost.shape[2]
        ti.loop_config(block_dim=lanes)
        for t in range(ys.shape[0] * lanes):
            prev = ti.simt.block.SharedArray((lanes,), ti.i32)
            red = ti.simt.block.SharedArray((lanes,), ti.i32)
            i = t // lanes
            k = t % lanes
            y = ys[i]
            x = xs[i]
            v = BIG
            if k < nd:
                v = ti.cast(cost[y, x, k], ti.i32)
                s[y, x, k] = v + accumulate * s[y, x, k]
            py, px = y, x  # the step: from (py, px) to (y, x)
            y, x = y + dy, x + dx
            while 0 <= y < h and 0 <= x < w:
                prev[k] = v
                red[k] = v
                ti.simt.block.sync()
                stride = lanes // 2
                while stride > 0:
                    if k < stride:
                        red[k] = ti.min(red[k], red[k + stride])
                    ti.simt.block.sync()
                    stride //= 2
                minp = red[0]
                lm = BIG
                ln = BIG
                if k > 0:
                    lm = prev[k - 1]
                if k + 1 < nd:
                    ln = prev[k + 1]
                p2e = _step_p2(img, y, x, py, px, p1, p2, adaptive)
                if k < nd:
                    cand = ti.min(ti.min(v, lm + p1), ti.min(ln + p1, minp + p2e))
                    v = ti.cast(cost[y, x, k], ti.i32) + cand - minp
                    s[y, x, k] = v + accumulate * s[y, x, k]
                ti.simt.block.sync()  # every lane has read prev and red[0] before the next step writes them
                py, px = y, x  # the step: from (py, px) to (y, x)
                y, x = y + dy, x + dx

    _TILED[lanes] = agg
    return agg


@ti.func
def subpixel_offset16(sp, sn, best) -> ti.i32:
    """As _numpy.subpixel_offset16 (its numerator is never negative), in 64-bit."""
    a, b, c = ti.cast(sp, ti.i64), ti.cast(sn, ti.i64), ti.cast(best, ti.i64)
    denom2 = ti.max(a + b - 2 * c, 1)
    return ti.cast(((a - b) * DISP_SCALE + 17 * denom2) // (2 * denom2) - 8, ti.i32)


@ti.kernel
def _select(s: _i32_3, disp: _i16_2, kout: _i32_2, min_d: ti.i32, uniq: ti.i64, subpixel: ti.i32):
    h, w, nd = s.shape[0], s.shape[1], s.shape[2]
    for y, x in ti.ndrange(h, w):
        best = BIG
        kb = 0
        for k in range(nd):
            v = s[y, x, k]
            if v < best:
                best = v
                kb = k
        second = BIG
        for k in range(nd):
            if k < kb - 1 or k > kb + 1:
                second = ti.min(second, s[y, x, k])
        d16 = (min_d + kb) * DISP_SCALE
        if subpixel != 0 and 0 < kb < nd - 1:
            d16 += subpixel_offset16(s[y, x, kb - 1], s[y, x, kb + 1], best)
        if ti.cast(best, ti.i64) * 10000 > ti.cast(second, ti.i64) * uniq:
            d16 = (min_d - 1) * DISP_SCALE
        disp[y, x] = ti.cast(d16, ti.i16)
        kout[y, x] = kb


@ti.kernel
def _right_winner(s: _i32_3, dr: _i32_2, min_d: ti.i32):
    h, w, nd = s.shape[0], s.shape[1], s.shape[2]
    for y, xr in ti.ndrange(h, w):
        best = NONE
        kb = 0
        for k in range(nd):
            x = xr + min_d + k
            v = NONE
            if 0 <= x < w:
                v = s[y, x, k]
            if v < best:
                best = v
                kb = k
        dr[y, xr] = min_d + kb


@ti.kernel
def _lr_check(disp: _i16_2, out: _i16_2, kin: _i32_2, dr: _i32_2, min_d: ti.i32, max_diff: ti.i32):
    h, w = disp.shape[0], disp.shape[1]
    for y, x in ti.ndrange(h, w):
        dl = min_d + kin[y, x]
        xr = x - dl
        v = ti.cast((min_d - 1) * DISP_SCALE, ti.i16)
        if 0 <= xr < w:
            if ti.abs(dl - dr[y, xr]) <= max_diff:
                v = disp[y, x]
        out[y, x] = v


# Devillard's median-of-9 network (19 compare-exchanges; after them the median is element 4)
_MED9 = ((1, 2), (4, 5), (7, 8), (0, 1), (3, 4), (6, 7), (1, 2), (4, 5), (7, 8), (0, 3), (5, 8), (4, 7),
         (3, 6), (1, 4), (2, 5), (4, 7), (4, 2), (6, 4), (4, 2))


@ti.func
def _median_at(src: ti.template(), dst: ti.template(), y, x):
    h, w = src.shape[0], src.shape[1]
    v = [ti.cast(src[ti.min(ti.max(y + i // 3 - 1, 0), h - 1), ti.min(ti.max(x + i % 3 - 1, 0), w - 1)], ti.i32)
         for i in ti.static(range(9))]
    for a, b in ti.static(_MED9):
        lo = ti.min(v[a], v[b])
        v[b] = ti.max(v[a], v[b])
        v[a] = lo
    dst[y, x] = ti.cast(v[4], ti.i16)


@ti.kernel
def _median3(src: _i16_2, dst: _i16_2):
    """The 3x3 median, a thread a pixel (GPUs)."""
    for y, x in ti.ndrange(src.shape[0], src.shape[1]):
        _median_at(src, dst, y, x)


@ti.kernel
def _median3_rows(src: _i16_2, dst: _i16_2):
    """The 3x3 median a row a block (see TASK; the CPU: the flattened loop's divisions cost
    more, 8.5 ms against 4.8 on one thread, Motorcycle)."""
    for i in range(src.shape[0] * TASK):
        if i % TASK == 0:
            y = i // TASK
            for x in range(src.shape[1]):
                _median_at(src, dst, y, x)


# ------------------------------------------------------------------ the "vec" layout (CPU)
# Taichi's CPU code is scalar, except that LLVM's SLP vectoriser packs the lanes of a vector
# value loaded and stored whole: an ndarray of 16-lane vectors (the disparities of a pixel in
# 16-wide chunks) gets SSE code, and the same loop over scalar elements does not (each scalar
# store makes LLVM reload the array's pointer and shape, so no two accesses pack). The line
# walk keeps the path's previous costs in registers (a local matrix, the chunk count a
# compile-time constant: at most MAX_VEC_CHUNKS), as int16 (SSE2 has a 16-bit minimum, not a
# 32-bit one), and S is int16 too when every sum fits. Measured on Motorcycle at 64
# disparities, 8 paths (2-core VM, both threads): aggregation 0.92-1.0 s in the line kernel,
# 0.18-0.19 s with int32 chunks in a scratch row, 0.036-0.085 s in registers (the VM drifts).
VEC = 16  # disparities a vector: the widest that stayed fast (8: 0.37 s, 32: 0.34 s, scratch-row kernel)
MAX_VEC_CHUNKS = 16  # 256 disparities: the unrolled line walk's size (compile time grows with it)
BIG16 = 1 << 14  # "no cost" in a path's int16 costs: above any L (<= 255 + 4000), BIG16 + P1 fits
TOP16 = 2**15 - 1  # "no sum" in an int16 S, which holds sums below it only
_vu8_3 = ti.types.ndarray(dtype=ti.types.vector(VEC, ti.u8), ndim=3)


def summed_dtype(params: SGMParams):
    """int16 when every summed cost is below TOP16 (8 paths of census 9x7 with P2 <= 3900), else int32."""
    return ti.i16 if params.summed_cost_max < TOP16 else ti.i32


@ti.func
def _lanes(c):
    """The disparity indices k of chunk c's lanes."""
    return ti.Vector([c * VEC + lane for lane in ti.static(range(VEC))])


_vi32_2 = ti.types.ndarray(dtype=ti.types.vector(VEC, ti.i32), ndim=2)
_vu64_2 = ti.types.ndarray(dtype=ti.types.vector(VEC, ti.u64), ndim=2)
# Stores: Taichi computes a lane's address just before storing it, and LLVM, not knowing that
# the store leaves the array's pointer alone, reloads the pointer for the next lane, so no two
# stores pack. Reading the destination first has every lane's address computed before the
# first store; then the stores, and the arithmetic feeding them, pack into SSE code. The read
# value is kept where ``keep_old`` (always 0; a kernel argument, so that the read stays) says.
# Measured (Motorcycle, 2-core VM): census 9x7 15-19 -> 5.6 ms an image, cost 31-48 -> 9-12 ms.


def grouped(img: np.ndarray) -> np.ndarray:
    """An (h, w) image as (h, groups + 2, 16): 16-pixel vectors of each row, a group of its
    first pixel before them and copies of its last pixel after (so a census window within 16
    columns of either edge reads what clamping the column would)."""
    h, w = img.shape
    ng = -(-w // VEC)
    out = np.empty((h, (ng + 2) * VEC), np.int32)
    out[:, :VEC] = img[:, :1]
    out[:, VEC:VEC + w] = img
    out[:, VEC + w:] = img[:, -1:]
    return out.reshape(h, ng + 2, VEC)


@ti.kernel
def _to_groups(img: _i32_2, out: _vi32_2, keep_old: ti.i32):
    """grouped() on the device: each row's 16-pixel groups with its edge pixels repeated either side."""
    h, w = img.shape[0], img.shape[1]
    for t_ in range(h * TASK):  # a row a block (see TASK)
        if t_ % TASK == 0:
            y = t_ // TASK
            for g in range(out.shape[1]):
                v = ti.Vector([img[y, ti.min(ti.max((g - 1) * VEC + lane, 0), w - 1)] for lane in ti.static(range(VEC))])
                old = out[y, g]
                out[y, g] = ti.select(keep_old != 0, old, v)


@ti.kernel
def _census_groups(img: _vi32_2, out: _vu64_2, keep_old: ti.i32, rx: ti.template(), ry: ti.template()):
    """_census on 16 pixels of a row at once (``img`` from grouped()): each neighbour vector a
    static lane shuffle of three loaded groups; the codes built as two 32-bit halves (SSE2 has
    32-bit lanes four to a register, 64-bit ones two)."""
    h, ng = out.shape[0], out.shape[1]
    nx = ti.static(2 * rx + 1)
    n_hi = ti.static(nx * (2 * ry + 1) - 1 - 32)  # comparisons in the high half: the first ones
    for t_ in range(h * TASK):  # a row a block (see TASK)
        if t_ % TASK == 0:
            y = t_ // TASK
            for g in range(ng):
                c = img[y, g + 1]
                hi = ti.Vector([0] * VEC, ti.u32)
                lo = ti.Vector([0] * VEC, ti.u32)
                for wy in ti.static(range(2 * ry + 1)):
                    yy = ti.min(ti.max(y + wy - ry, 0), h - 1)
                    a, b, e = img[yy, g], img[yy, g + 1], img[yy, g + 2]
                    row = [a[i] for i in ti.static(range(VEC))] + [b[i] for i in ti.static(range(VEC))] + \
                          [e[i] for i in ti.static(range(VEC))]
                    for wx in ti.static(range(nx)):
                        if ti.static(wy != ry or wx != rx):
                            t = ti.static(wy * nx + wx - (1 if wy * nx + wx > ry * nx + rx else 0))  # its bit, from the top
                            nb = ti.Vector([row[VEC + wx - rx + lane] for lane in ti.static(range(VEC))])
                            bit = ti.cast(nb < c, ti.u32)
                            if ti.static(t < n_hi):
                                hi = (hi << ti.u32(1)) | bit
                            else:
                                lo = (lo << ti.u32(1)) | bit
                old = out[y, g]
                out[y, g] = ti.select(keep_old != 0, old, (ti.cast(hi, ti.u64) << ti.u64(32)) | ti.cast(lo, ti.u64))


@ti.func
def first_minimum(vol: ti.template(), y, x, nd, top: ti.template(), sdt: ti.template(), nc: ti.template(),
                  ragged: ti.template()):
    """The smallest of vol[y, x]'s num_d sums (16-disparity chunks; every sum below ``top``) and
    the first disparity holding it: each chunk's minimum, the first chunk reaching the least,
    then the first lane there equal to it. (The lane-wise select over every chunk, then one
    minimum, stays scalar code: LLVM vectorises minima of loaded values, not of the lane
    numbers.)"""
    best = ti.cast(top, sdt)
    jb = 0
    for jj in ti.static(range(nc)):
        j = ti.static(nc - 1 - jj)  # last first, so that the first chunk wins ties
        v = vol[y, x, j]
        if ti.static(ragged and j == nc - 1):
            v = ti.select(_lanes(j) < nd, v, ti.cast(top, sdt))
        mj = v.min()
        if mj <= best:
            best = mj
            jb = j
    # a ragged chunk's lanes past num_d come after the lane holding its minimum
    eq = vol[y, x, jb] == ti.Vector([best] * VEC, sdt)
    lane = ti.select(eq, ti.Vector([i for i in ti.static(range(VEC))], sdt), ti.Vector([VEC] * VEC, sdt)).min()
    return best, jb * VEC + ti.cast(lane, ti.i32)


@ti.func
def second_minimum(vol: ti.template(), y, x, kb, nd, top: ti.template(), sdt: ti.template(), nc: ti.template(),
                   ragged: ti.template()):
    """The least of vol[y, x]'s sums away from disparity index kb by more than one (``top``
    where there is none): a minimum over the chunks of a lane-wise select of the sums (a select
    of loaded values packs into SSE; one of constant flags stayed scalar)."""
    kbv = ti.Vector([kb] * VEC, sdt)
    sec = ti.Vector([top] * VEC, sdt)
    for j in ti.static(range(nc)):
        d = ti.cast(_lanes(j), sdt) - kbv
        away = (d > 1) | (d < -1)
        if ti.static(ragged and j == nc - 1):
            away = away & (_lanes(j) < nd)
        sec = ti.min(sec, ti.select(away, vol[y, x, j], ti.cast(top, sdt)))
    return sec.min()


@ti.kernel
def _cost_groups(cl: _vu64_2, cr: _vu64_2, cost: _vu8_3, min_d_groups: ti.i32, bits: ti.i32, keep_old: ti.i32,
                 min_d_lanes: ti.template()):
    """_cost from grouped census codes, 16 pixels of a row at once: min_d = 16 min_d_groups +
    min_d_lanes, so the right codes of each pixel's chunk (columns x - min_d - 16 j - lane) are
    a static shuffle of three loaded groups; the worst cost where a column leaves the image."""
    h, w, nc, ng = cost.shape[0], cost.shape[1], cost.shape[2], cl.shape[1]
    for t_ in range(h * TASK):  # a row a block (see TASK)
        if t_ % TASK == 0:
            y = t_ // TASK
            for g in range(ng):
                left = cl[y, g]
                for j in range(nc):  # a runtime loop: the shuffles depend on the pixel only (compile time)
                    base = g - j - min_d_groups  # the group of column 16 base + o, o in [-32, 16)
                    r = [ti.Vector([0] * VEC, ti.u64) for _ in ti.static(range(3))]
                    for q in ti.static(range(3)):
                        if 0 <= base - 2 + q < ng:
                            r[q] = cr[y, base - 2 + q]
                    codes = [r[q][lane] for q in ti.static(range(3)) for lane in ti.static(range(VEC))]
                    for i in ti.static(range(VEC)):
                        x = g * VEC + i
                        if x < w:
                            o = ti.static([i - min_d_lanes - lane for lane in range(VEC)])
                            rc = ti.Vector([codes[2 * VEC + o[lane]] for lane in ti.static(range(VEC))], ti.u64)
                            xr = ti.Vector([VEC * base + o[lane] for lane in ti.static(range(VEC))])
                            v = ti.select((xr >= 0) & (xr < w), ti.cast(ti.math.popcnt(left[i] ^ rc), ti.i32), bits)
                            old = cost[y, x, j]
                            cost[y, x, j] = ti.select(keep_old != 0, old, ti.cast(v, ti.u8))


@ti.kernel
def _intensity_cost_vec(left: _i32_2, right: _i32_2, cost: _vu8_3, min_d: ti.i32, bt: ti.i32):
    h, w, nc = cost.shape[0], cost.shape[1], cost.shape[2]
    for y, x in ti.ndrange(h, w):
        for j in range(nc):
            xr0 = x - (min_d + j * VEC)
            cost[y, x, j] = ti.Vector([_intensity_value(left, right, y, x, xr0 - lane, bt)
                                       for lane in ti.static(range(VEC))], ti.u8)


@functools.lru_cache(maxsize=None)
def vec_right_winner(sdt, top: int):
    """The right view's winner over a volume of 16-disparity chunks of dtype ``sdt``, every sum
    below ``top`` (SGM's summed costs, block matching's window sums)."""
    _vs_3 = ti.types.ndarray(dtype=ti.types.vector(VEC, sdt), ndim=3)

    @ti.kernel
    def right_winner(s: _vs_3, dr: _i32_2, nd: ti.i32, min_d: ti.i32, nc: ti.template(), ragged: ti.template()):
        """_right_winner streamed along each row: after left pixel x, lane k of the running
        minima (and their disparities) belongs to right pixel x - min_d - k, so every lane
        compares with the pixel's chunk at once; then the top lane's right pixel is done and
        the lanes move up one (lanes past num_d never take a value, so they only pass theirs
        on). Disparities are met in increasing order, so a strict < keeps the first minimum,
        as the scalar kernel does."""
        h, w = s.shape[0], s.shape[1]
        top_lane = nc * VEC - 1
        for t_ in range(h * TASK):  # a row a block (see TASK)
            if t_ % TASK == 0:
                y = t_ // TASK
                best = [ti.Vector([top] * VEC, sdt) for _ in ti.static(range(nc))]
                arg = [ti.Vector([0] * VEC, sdt) for _ in ti.static(range(nc))]
                for x in range(min_d, w + min_d + top_lane):
                    if 0 <= x < w:
                        for j in ti.static(range(nc)):
                            v = s[y, x, j]
                            if ti.static(ragged and j == nc - 1):
                                v = ti.select(_lanes(j) < nd, v, ti.cast(top, sdt))
                            better = v < best[j]
                            best[j] = ti.select(better, v, best[j])
                            arg[j] = ti.select(better, ti.cast(_lanes(j), sdt), arg[j])
                    xr = x - min_d - top_lane
                    if xr >= 0:
                        dr[y, xr] = min_d + ti.cast(arg[nc - 1][VEC - 1], ti.i32)
                    for jj in ti.static(range(nc)):  # every lane up one, the last chunk first
                        j = ti.static(nc - 1 - jj)
                        b_in = ti.cast(top, sdt)
                        k_in = ti.cast(0, sdt)
                        if ti.static(j > 0):
                            b_in = best[j - 1][VEC - 1]
                            k_in = arg[j - 1][VEC - 1]
                        best[j] = ti.Vector([b_in] + [best[j][lane] for lane in ti.static(range(VEC - 1))], sdt)
                        arg[j] = ti.Vector([k_in] + [arg[j][lane] for lane in ti.static(range(VEC - 1))], sdt)
    return right_winner


@ti.func
def _put_chunk(lp: ti.template(), s: ti.template(), y, x, v, acc, nd, sdt: ti.template(), j: ti.template(),
               nc: ti.template(), ragged: ti.template()):
    """Chunk j of the path's new costs ``v``: kept as the next step's previous costs (lanes past
    num_d at BIG16) and added into S (0 there); returns them."""
    if ti.static(ragged and j == nc - 1):
        v = ti.select(_lanes(j) < nd, v, ti.cast(BIG16, ti.i16))
    for lane in ti.static(range(VEC)):
        lp[j, lane] = v[lane]
    sv = ti.cast(v, sdt) + acc * s[y, x, j]
    if ti.static(ragged and j == nc - 1):
        sv = ti.select(_lanes(j) < nd, sv, ti.cast(0, sdt))
    s[y, x, j] = sv
    return v


@functools.lru_cache(maxsize=None)
def vec_kernels(sdt):
    """The aggregation, selection and right-view winner on 16-disparity chunks with S of dtype
    ``sdt`` (ti.i16 or ti.i32). Each takes the chunk count ``nc`` (and whether the last chunk
    is ragged, num_d not a multiple of 16) as compile-time constants."""
    top = TOP16 if sdt == ti.i16 else BIG
    _vs_3 = ti.types.ndarray(dtype=ti.types.vector(VEC, sdt), ndim=3)

    @ti.kernel
    def aggregate(cost: _vu8_3, img: _i32_2, s: _vs_3, ys: _i32_1, xs: _i32_1, nd: ti.i32, dy: ti.i32, dx: ti.i32,
                  p1: ti.i32, p2: ti.i32, adaptive: ti.i32, accumulate: ti.i32,
                  nc: ti.template(), ragged: ti.template(), backward: ti.template()):
        """_aggregate on 16-disparity chunks: L(p - r, k - 1) and L(p - r, k + 1) are the
        chunk's previous costs shifted a lane, the shifted-in lanes taken from the neighbouring
        chunks (BIG16 past either end). ``ragged``: the last chunk's lanes past num_d held at
        BIG16 in L, so they are never a neighbour's candidate nor a minimum, and 0 in S.
        ``backward`` (a path walking towards lower addresses): the chunks taken last to first,
        so that every access runs the way the line does (the other order measured 2-3x slower
        on those paths)."""
        h, w = cost.shape[0], cost.shape[1]
        for t_ in range(ys.shape[0] * TASK):  # a path line a block (see TASK)
            if t_ % TASK == 0:
                i = t_ // TASK
                y = ys[i]
                x = xs[i]
                big = ti.cast(BIG16, ti.i16)
                p1v = ti.cast(p1, ti.i16)
                acc = ti.cast(accumulate, sdt)
                lp = ti.Matrix([[BIG16] * VEC for _ in ti.static(range(nc))], ti.i16)  # the previous costs
                mv = ti.Vector([BIG16] * VEC, ti.i16)
                for jj in ti.static(range(nc)):  # the path starts here: L = C
                    j = ti.static(nc - 1 - jj if backward else jj)
                    mv = ti.min(mv, _put_chunk(lp, s, y, x, ti.cast(cost[y, x, j], ti.i16), acc, nd, sdt, j, nc, ragged))
                minp = ti.cast(mv.min(), ti.i32)
                py, px = y, x  # the step: from (py, px) to (y, x)
                y, x = y + dy, x + dx
                while 0 <= y < h and 0 <= x < w:
                    p2e = _step_p2(img, y, x, py, px, p1, p2, adaptive)
                    jump = ti.cast(minp + p2e, ti.i16)
                    m16 = ti.cast(minp, ti.i16)
                    mv = ti.Vector([BIG16] * VEC, ti.i16)
                    carry = big  # the chunk taken before's edge lane (its previous cost), BIG16 at the end
                    for jj in ti.static(range(nc)):
                        j = ti.static(nc - 1 - jj if backward else jj)
                        cur = ti.Vector([lp[j, lane] for lane in ti.static(range(VEC))], ti.i16)
                        edge = big  # the next chunk's edge lane, not yet overwritten
                        if ti.static(backward):
                            if ti.static(j > 0):
                                edge = lp[j - 1, VEC - 1]
                        else:
                            if ti.static(j < nc - 1):
                                edge = lp[j + 1, 0]
                        below = edge if ti.static(backward) else carry  # L(q, k - 1) of lane 0
                        above = carry if ti.static(backward) else edge  # L(q, k + 1) of the last lane
                        lm = ti.Vector([below] + [cur[lane] for lane in ti.static(range(VEC - 1))], ti.i16)
                        ln = ti.Vector([cur[lane + 1] for lane in ti.static(range(VEC - 1))] + [above], ti.i16)
                        cand = ti.min(ti.min(cur, lm + p1v), ti.min(ln + p1v, jump))
                        carry = cur[0] if ti.static(backward) else cur[VEC - 1]
                        v = ti.cast(cost[y, x, j], ti.i16) + (cand - m16)
                        mv = ti.min(mv, _put_chunk(lp, s, y, x, v, acc, nd, sdt, j, nc, ragged))
                    minp = ti.cast(mv.min(), ti.i32)
                    py, px = y, x  # the step: from (py, px) to (y, x)
                    y, x = y + dy, x + dx

    @ti.kernel
    def select(s: _vs_3, disp: _i16_2, kout: _i32_2, nd: ti.i32, min_d: ti.i32, uniq: ti.i64, subpixel: ti.i32,
               nc: ti.template(), ragged: ti.template()):
        """_select in whole-vector operations: the minimum and the first disparity holding it
        (first_minimum), the best outside its neighbours (second_minimum); the neighbours' sums
        loaded by index."""
        h, w = s.shape[0], s.shape[1]
        for t_ in range(h * TASK):  # a row a block (see TASK)
            if t_ % TASK == 0:
                y = t_ // TASK
                for x in range(w):
                    best, kb = first_minimum(s, y, x, nd, top, sdt, nc, ragged)
                    second = ti.cast(second_minimum(s, y, x, kb, nd, top, sdt, nc, ragged), ti.i32)
                    if second == top:
                        second = BIG
                    best32 = ti.cast(best, ti.i32)
                    d16 = (min_d + kb) * DISP_SCALE
                    if subpixel != 0 and 0 < kb < nd - 1:
                        sp = ti.cast(s[y, x, (kb - 1) // VEC][(kb - 1) % VEC], ti.i32)
                        sn = ti.cast(s[y, x, (kb + 1) // VEC][(kb + 1) % VEC], ti.i32)
                        d16 += subpixel_offset16(sp, sn, best32)
                    if ti.cast(best32, ti.i64) * 10000 > ti.cast(second, ti.i64) * uniq:
                        d16 = (min_d - 1) * DISP_SCALE
                    disp[y, x] = ti.cast(d16, ti.i16)
                    kout[y, x] = kb

    return aggregate, select, vec_right_winner(sdt, top)


# ------------------------------------------------------------------ the "words" layout (CUDA)
# Warp's words layout (hpec/kernels/sgm/_warp.py, _word_aggregate / _word_select) in Taichi: a
# CUDA warp a path line (every path's lines in one launch), lane l holding the pixel's 32-bit cost
# words l nw .. l nw + nw - 1 (disparities 4 (l nw + q) + b, consecutive); one 4-byte load and
# store a word a step; the step's minimum by a butterfly of five warp shuffles (Taichi has no
# __reduce_min_sync) and the lane's two end neighbours by two more. Each path's L is stored in its
# own plane (uint8, or uint16 where C + P2 passes 255) and the selection sums the planes, a warp a
# pixel, so S is never stored. CUDA only (Taichi's warp intrinsics); the launches count every
# line's or pixel's 32 threads, so each warp's lanes walk the same line through the same steps.
WARP = 32
KBITS = 10  # a disparity index below 1024 packed under a summed cost: S * 1024 + k
_u32_1 = ti.types.ndarray(dtype=ti.u32, ndim=1)
WORDS_BLOCK = 128  # threads a block of the words kernels: four lines or pixels


@ti.func
def _full_mask():
    return ti.u32(0xFFFFFFFF)


@ti.func
def _warp_min(v):
    """The minimum of ``v`` over the 32 lanes of the warp (every lane gets it)."""
    m = v
    for o in ti.static((16, 8, 4, 2, 1)):
        m = ti.min(m, ti.simt.warp.shfl_xor_i32(_full_mask(), m, o))
    return m


@ti.func
def _byte(word, b: ti.template()):
    """Byte b of a cost word: the cost of disparity 4 word + b (little-endian)."""
    return ti.cast((word >> ti.u32(8 * b)) & ti.u32(0xFF), ti.i32)


@ti.kernel
def _cost_words(cl: _u64_2, cr: _u64_2, cost: _u32_1, min_d: ti.i32, bits: ti.i32):
    """The census cost volume as uint32 words, a thread per pixel and 4 disparities (byte b of
    word q: disparity 4 q + b), flat (h, w, num_d / 4)."""
    h, w = cl.shape[0], cl.shape[1]
    words = cost.shape[0] // (h * w)
    for y, x, q in ti.ndrange(h, w, words):
        c = cl[y, x]
        word = ti.u32(0)
        for b in ti.static(range(4)):
            v = _census_value(c, cr, y, x - (min_d + 4 * q + b), bits)
            word |= ti.cast(v, ti.u32) << ti.u32(8 * b)
        cost[(y * w + x) * words + q] = word


@ti.kernel
def _intensity_cost_words(left: _i32_2, right: _i32_2, cost: _u32_1, min_d: ti.i32, bt: ti.i32):
    """_intensity_cost into the words layout's flat uint32 volume, a thread per pixel and 4 disparities."""
    h, w = left.shape[0], left.shape[1]
    words = cost.shape[0] // (h * w)
    for y, x, q in ti.ndrange(h, w, words):
        word = ti.u32(0)
        for b in ti.static(range(4)):
            v = _intensity_value(left, right, y, x, x - (min_d + 4 * q + b), bt)
            word |= ti.cast(v, ti.u32) << ti.u32(8 * b)
        cost[(y * w + x) * words + q] = word


@functools.lru_cache(maxsize=None)
def word_kernels(nw: int, wide: bool, block: int = WORDS_BLOCK):
    """The words layout's aggregation and selection for ``nw`` cost words a lane, uint16 L
    planes if ``wide`` (else uint8), ``block`` threads a block (a multiple of 32)."""
    g = 4 * nw  # disparities a lane
    lw = 2 if wide else 1  # L words a cost word

    @ti.func
    def load(cost: ti.template(), base, w0, words):
        r = ti.Vector([0] * nw, dt=ti.u32)
        for q in ti.static(range(nw)):
            if w0 + q < words:
                r[q] = cost[base + w0 + q]
        return r

    @ti.func
    def store(lbuf: ti.template(), base, w0, words, v):
        # v's valid words into lbuf from L word index base (the pixel's first L word)
        for q in ti.static(range(nw)):
            if w0 + q < words:
                if ti.static(wide):
                    a = base + 2 * (w0 + q)
                    lbuf[a] = ti.cast(v[4 * q], ti.u32) | (ti.cast(v[4 * q + 1], ti.u32) << ti.u32(16))
                    lbuf[a + 1] = ti.cast(v[4 * q + 2], ti.u32) | (ti.cast(v[4 * q + 3], ti.u32) << ti.u32(16))
                else:
                    lbuf[base + w0 + q] = (ti.cast(v[4 * q], ti.u32) | (ti.cast(v[4 * q + 1], ti.u32) << ti.u32(8))
                                           | (ti.cast(v[4 * q + 2], ti.u32) << ti.u32(16))
                                           | (ti.cast(v[4 * q + 3], ti.u32) << ti.u32(24)))

    @ti.kernel
    def aggregate(cost: _u32_1, img: _i32_2, lbuf: _u32_1, ys: _i32_1, xs: _i32_1, dys: _i32_1, dxs: _i32_1,
                  pis: _i32_1, words: ti.i32, p1: ti.i32, p2: ti.i32, adaptive: ti.i32):
        h, w = img.shape[0], img.shape[1]
        ti.loop_config(block_dim=block)
        for t in range(ys.shape[0] * WARP):
            i = t // WARP
            lane = t % WARP
            y, x, dy, dx = ys[i], xs[i], dys[i], dxs[i]
            w0 = lane * nw
            src_up = (lane + WARP - 1) % WARP  # the lanes a shuffle reads
            src_dn = (lane + 1) % WARP
            n = h + w  # the line's pixels, counted once (no bounds test a step)
            if dy > 0:
                n = ti.min(n, h - y)
            elif dy < 0:
                n = ti.min(n, y + 1)
            if dx > 0:
                n = ti.min(n, w - x)
            elif dx < 0:
                n = ti.min(n, x + 1)
            lpix = words * lw  # L words a pixel
            step = dy * w + dx
            cstep = step * words  # cost words from one pixel to the next
            lstep = step * lpix
            pix = y * w + x
            co = pix * words  # the pixel's first cost word, and its first L word in path pis[i]
            lo = (pis[i] * h * w + pix) * lpix
            r = load(cost, co, w0, words)
            v = ti.Vector([BIG] * g, dt=ti.i32)
            for q in ti.static(range(nw)):  # the path starts here: L = C (BIG in the words past num_d)
                if w0 + q < words:
                    for b in ti.static(range(4)):
                        v[4 * q + b] = _byte(r[q], b)
            store(lbuf, lo, w0, words, v)
            nxt = ti.Vector([0] * nw, dt=ti.u32)
            if n > 1:
                nxt = load(cost, co + cstep, w0, words)
            for s in range(1, n):  # every lane of the warp takes the same steps: each shuffle together
                cur = nxt
                co += cstep
                lo += lstep
                if s + 1 < n:  # prefetch the next pixel's costs
                    nxt = load(cost, co + cstep, w0, words)
                m = v[0]
                for j in ti.static(range(1, g)):
                    m = ti.min(m, v[j])
                minp = _warp_min(m)
                su = ti.simt.warp.shfl_sync_i32(_full_mask(), v[g - 1], src_up)
                sd = ti.simt.warp.shfl_sync_i32(_full_mask(), v[0], src_dn)
                up = BIG  # L(k - 1) of this lane's first disparity
                dn = BIG  # L(k + 1) of its last
                if lane > 0:
                    up = su
                if lane < WARP - 1:
                    dn = sd
                yy, xx = y + s * dy, x + s * dx
                base = minp + _step_p2(img, yy, xx, yy - dy, xx - dx, p1, p2, adaptive)
                prev = up  # the previous pixel's L(k - 1), before this step overwrites it
                for q in ti.static(range(nw)):
                    if w0 + q < words:
                        for b in ti.static(range(4)):
                            j = ti.static(4 * q + b)
                            old = v[j]
                            ln = dn
                            if ti.static(j + 1 < g):
                                ln = v[j + 1]
                            cand = ti.min(ti.min(old, prev + p1), ti.min(ln + p1, base))
                            v[j] = _byte(cur[q], b) + cand - minp
                            prev = old
                store(lbuf, lo, w0, words, v)

    @ti.kernel
    def select(lbuf: _u32_1, disp: _i16_2, kout: _i32_2, rpack: _i32_2, paths: ti.i32, words: ti.i32, min_d: ti.i32,
               uniq: ti.i64, subpixel: ti.i32, right: ti.i32):
        """Sum over the paths, winner, second best, right-view winner and subpixel step, a warp a
        pixel: as _select and _right_winner (lowest k on ties), S never stored. ``right``: each
        cell offers S * 1024 + k to its right-view pixel x - d by an atomic minimum in ``rpack``
        (filled with NONE first; _unpack_right reads it)."""
        h, w = disp.shape[0], disp.shape[1]
        ti.loop_config(block_dim=block)
        for t in range(h * w * WARP):
            i = t // WARP
            lane = t % WARP
            nd = 4 * words
            y = i // w
            x = i - y * w
            w0 = lane * nw
            plane = h * w * words * lw  # L words a path
            base = i * words * lw  # this pixel's first L word in path 0
            sv = ti.Vector([BIG] * g, dt=ti.i32)
            pk = ti.Vector([NONE] * g, dt=ti.i32)
            for q in ti.static(range(nw)):
                if w0 + q < words:
                    if ti.static(wide):
                        a0 = 0
                        a1 = 0
                        a2 = 0
                        a3 = 0
                        for p in range(paths):
                            o = p * plane + base + 2 * (w0 + q)
                            u, u2 = lbuf[o], lbuf[o + 1]
                            a0 += ti.cast(u & ti.u32(0xFFFF), ti.i32)
                            a1 += ti.cast(u >> ti.u32(16), ti.i32)
                            a2 += ti.cast(u2 & ti.u32(0xFFFF), ti.i32)
                            a3 += ti.cast(u2 >> ti.u32(16), ti.i32)
                        sv[4 * q] = a0
                        sv[4 * q + 1] = a1
                        sv[4 * q + 2] = a2
                        sv[4 * q + 3] = a3
                    else:  # the even and the odd bytes in two 16-bit halves: four sums from two adds a path
                        ev = ti.u32(0)
                        od = ti.u32(0)
                        for p in range(paths):
                            u = lbuf[p * plane + base + w0 + q]
                            ev += u & ti.u32(0x00FF00FF)
                            od += (u >> ti.u32(8)) & ti.u32(0x00FF00FF)
                        sv[4 * q] = ti.cast(ev & ti.u32(0xFFFF), ti.i32)
                        sv[4 * q + 1] = ti.cast(od & ti.u32(0xFFFF), ti.i32)
                        sv[4 * q + 2] = ti.cast(ev >> ti.u32(16), ti.i32)
                        sv[4 * q + 3] = ti.cast(od >> ti.u32(16), ti.i32)
                    for b in ti.static(range(4)):
                        k = 4 * (w0 + q) + b
                        code = (sv[4 * q + b] << KBITS) | k
                        pk[4 * q + b] = code
                        xr = x - min_d - k
                        if right != 0 and 0 <= xr < w:
                            ti.atomic_min(rpack[y, xr], code)
            m = pk[0]
            for j in ti.static(range(1, g)):
                m = ti.min(m, pk[j])
            bp = _warp_min(m)
            kb = bp & ((1 << KBITS) - 1)
            e = BIG
            for j in ti.static(range(g)):
                k = 4 * w0 + j
                if k < nd and (k < kb - 1 or k > kb + 1):
                    e = ti.min(e, sv[j])
            second = _warp_min(e)
            km = ti.max(kb - 1, 0)
            kn = ti.min(kb + 1, nd - 1)
            lm = (km >> 2) // nw  # the lane holding km, and its register
            jm = km - g * lm
            ln = (kn >> 2) // nw
            jn = kn - g * ln
            vp = 0
            vn = 0
            for j in ti.static(range(g)):
                if j == jm:
                    vp = sv[j]
                if j == jn:
                    vn = sv[j]
            sp = ti.simt.warp.shfl_sync_i32(_full_mask(), vp, lm)
            sn = ti.simt.warp.shfl_sync_i32(_full_mask(), vn, ln)
            if lane == 0:
                best = bp >> KBITS
                d16 = (min_d + kb) * DISP_SCALE
                if subpixel != 0 and 0 < kb < nd - 1:
                    d16 += subpixel_offset16(sp, sn, best)
                if ti.cast(best, ti.i64) * 10000 > ti.cast(second, ti.i64) * uniq:
                    d16 = (min_d - 1) * DISP_SCALE
                disp[y, x] = ti.cast(d16, ti.i16)
                kout[y, x] = kb

    return aggregate, select


@ti.kernel
def _unpack_right(rpack: _i32_2, dr: _i32_2, min_d: ti.i32):
    for y, xr in ti.ndrange(rpack.shape[0], rpack.shape[1]):
        code = rpack[y, xr]
        kb = 0  # no cell reaches this right pixel: as _right_winner, index 0
        if code != NONE:
            kb = code & ((1 << KBITS) - 1)
        dr[y, xr] = min_d + kb


@ti.kernel
def _sum_words(lbuf: _u32_1, s: _i32_3, paths: ti.i32, wide: ti.i32):
    """S from the words layout's L planes (for fetch_stage: the layout never stores it)."""
    h, w, nd = s.shape[0], s.shape[1], s.shape[2]
    for y, x, k in ti.ndrange(h, w, nd):
        acc = 0
        for p in range(paths):
            pix = p * h * w + y * w + x
            if wide != 0:
                u = lbuf[pix * (nd // 2) + k // 2]
                acc += ti.cast((u >> ti.u32(16 * (k % 2))) & ti.u32(0xFFFF), ti.i32)
            else:
                u = lbuf[pix * (nd // 4) + k // 4]
                acc += ti.cast((u >> ti.u32(8 * (k % 4))) & ti.u32(0xFF), ti.i32)
        s[y, x, k] = acc


@ti.kernel
def _fill_i32(a: _i32_2, v: ti.i32):
    for y, x in a:
        a[y, x] = v


# where the words layout's run is one compute graph by default: where test_taichi_words_graph
# (graph against plain launches, bit for bit) has passed; none yet (the layout is CUDA only and the
# graph was written when no GPU was at hand: add ti.cuda once that test has passed on one)
WORDS_GRAPH_CHECKED = ()


class SGMPlan:
    """Device buffers for one image size and disparity range; ``run`` launches every stage.

    ``aggregation``: ``"line"`` (one thread walks each path line), ``"vec"`` (CPU only, at most
    256 disparities: the line walk on 16-disparity vectors, the cost and summed volumes stored
    as such), ``"tile"`` (CUDA only: a block per line, a lane per disparity, at most 1024
    disparities), ``"words"`` (CUDA only: a warp a line, consecutive disparities a lane as
    32-bit words, each path's costs in its own plane, summed by the selection; a multiple of 4
    disparities, at most 1024: :func:`word_kernels`) or ``"auto"``: words on CUDA where it
    fits, else tile, vec on the CPU (line past their limits).
    """

    def __init__(self, rt, shape, min_d: int, num_d: int, params: SGMParams, aggregation: str = "auto"):
        h, w = shape
        wide = params.path_cost_max > 255  # the words layout's path costs as uint16 (else uint8)
        lwords = len(PATHS[params.paths]) * h * w * num_d // (2 if wide else 4)
        words_fit = num_d % 4 == 0 and num_d <= MAX_TILE_LANES and lwords <= 2**31 - 1
        if aggregation == "auto":
            if rt.is_cuda:
                aggregation = "words" if words_fit else "tile" if num_d <= MAX_TILE_LANES else "line"
            else:
                aggregation = "vec" if num_d <= MAX_VEC_CHUNKS * VEC else "line"
        if aggregation not in ("line", "vec", "tile", "words"):
            raise ValueError(f"aggregation must be 'auto', 'line', 'vec', 'tile' or 'words', got {aggregation!r}")
        if aggregation == "tile" and not rt.is_cuda:
            raise ValueError("tile aggregation needs CUDA: Taichi has block-shared arrays on CUDA only")
        if aggregation == "words" and not rt.is_cuda:
            raise ValueError("words aggregation needs CUDA: Taichi has warp shuffles on CUDA only")
        if aggregation == "words" and num_d % 4:
            raise ValueError(f"words aggregation needs num_disparities a multiple of 4, got {num_d}")
        if aggregation == "words" and not words_fit:
            raise ValueError(f"words aggregation takes at most {MAX_TILE_LANES} disparities and 2^31 - 1 words of path "
                             f"costs, got {num_d} disparities and {lwords} words ({h}x{w}, {params.paths} paths)")
        if aggregation == "vec" and rt.is_cuda:
            raise ValueError("vec aggregation is for the CPU (LLVM's SSE vectoriser): on CUDA use 'tile' or 'line'")
        if aggregation == "vec" and num_d > MAX_VEC_CHUNKS * VEC:
            raise ValueError(f"vec aggregation takes at most {MAX_VEC_CHUNKS * VEC} disparities, got {num_d}")
        if aggregation == "tile" and num_d > MAX_TILE_LANES:
            raise ValueError(f"tile aggregation takes at most {MAX_TILE_LANES} disparities, got {num_d}")
        self.aggregation = aggregation
        self.lanes = 1 << max(5, (num_d - 1).bit_length())  # a power of two for the tree reduction
        self.shape, self.min_d, self.num_d, self.params = shape, min_d, num_d, params
        self.is_cuda = rt.is_cuda
        self._cost_kernel = _cost_cells if rt.is_cuda else _cost
        nd = num_d
        self._left = ti.ndarray(ti.i32, shape=(h, w))
        self._right = ti.ndarray(ti.i32, shape=(h, w))
        self.vec = aggregation == "vec"
        self.census_groups = self.vec and params.cost == "census"
        self._stale_groups = False
        if self.census_groups:  # the images and codes as 16-pixel groups
            ng = -(-w // VEC)
            self.left16 = ti.ndarray(ti.types.vector(VEC, ti.i32), shape=(h, ng + 2))
            self.right16 = ti.ndarray(ti.types.vector(VEC, ti.i32), shape=(h, ng + 2))
            self.cl = ti.ndarray(ti.types.vector(VEC, ti.u64), shape=(h, ng))
            self.cr = ti.ndarray(ti.types.vector(VEC, ti.u64), shape=(h, ng))
        else:
            self.cl = ti.ndarray(ti.u64, shape=(h, w))
            self.cr = ti.ndarray(ti.u64, shape=(h, w))
        self.words = aggregation == "words"
        if self.words:  # flat uint32 words: the cost volume (h, w, nd / 4) and every path's L plane
            self.nw = -(-(nd // 4) // WARP)  # cost words a lane
            self.wide = wide
            self.cost = ti.ndarray(ti.u32, shape=(h * w * nd // 4,))
            self.lbuf = ti.ndarray(ti.u32, shape=(lwords,))
            self.rpack = ti.ndarray(ti.i32, shape=(h, w))  # the right-view winner, packed S * 1024 + k
            self.s = None  # summed on demand by fetch_stage
            self._words = word_kernels(self.nw, self.wide)
            # the run as one compute graph (Taichi launches ~9 kernels a frame, ~0.1 ms each on an
            # H100's host, from Python otherwise); settable, e.g. by the test
            self.words_graph = host.arch_in(WORDS_GRAPH_CHECKED)
            self._graph = None
            self.word_lines = []
            for c in all_path_lines(h, w, PATHS[params.paths]):  # ys, xs, dys, dxs, path indices
                a = ti.ndarray(ti.i32, shape=c.shape)
                a.from_numpy(c)
                self.word_lines.append(a)
        elif self.vec:
            self.chunks = nc = -(-nd // VEC)
            sdt = summed_dtype(params)
            self._vec = vec_kernels(sdt)
            self.cost = ti.ndarray(ti.types.vector(VEC, ti.u8), shape=(h, w, nc))
            self.s = ti.ndarray(ti.types.vector(VEC, sdt), shape=(h, w, nc))
        else:
            self.cost = ti.ndarray(ti.u8, shape=(h, w, nd))
            self.s = ti.ndarray(ti.i32, shape=(h, w, nd))
        self.k = ti.ndarray(ti.i32, shape=(h, w))
        self.dr = ti.ndarray(ti.i32, shape=(h, w))
        self.sel = ti.ndarray(ti.i16, shape=(h, w))
        self.chk = ti.ndarray(ti.i16, shape=(h, w))
        self.out = ti.ndarray(ti.i16, shape=(h, w))
        self.lines = []
        for dy, dx in PATHS[params.paths] if not self.words else ():
            ys, xs = path_starts(h, w, dy, dx)
            tys, txs = ti.ndarray(ti.i32, shape=ys.shape), ti.ndarray(ti.i32, shape=xs.shape)
            tys.from_numpy(ys)
            txs.from_numpy(xs)
            buf = None  # the line scratch: each line's previous costs
            if aggregation == "line":
                buf = ti.ndarray(ti.i32, shape=(ys.shape[0], nd))
            self.lines.append((dy, dx, tys, txs, buf))

    def _words_run_graph(self):
        """(compiled graph, its arguments) of the words layout's run(): the same kernels in the
        same order, launched from C++ (rpack's fill a kernel of its own). Built once a plan and
        Taichi program."""
        key = host.program_id()
        if self._graph is not None and self._graph[0] == key:
            return self._graph[1:]
        p, nd = self.params, self.num_d
        A, K = ti.graph.Arg, ti.graph.ArgKind
        arr = {"left": (ti.i32, 2), "right": (ti.i32, 2), "cost": (ti.u32, 1), "lbuf": (ti.u32, 1),
               "sel": (ti.i16, 2), "k": (ti.i32, 2), "rpack": (ti.i32, 2), "dr": (ti.i32, 2), "chk": (ti.i16, 2),
               "out": (ti.i16, 2), "cl": (ti.u64, 2), "cr": (ti.u64, 2)}
        arr.update({f"line{i}": (ti.i32, 1) for i in range(len(self.word_lines))})
        g = {n: A(K.NDARRAY, n, dt, ndim=nd_) for n, (dt, nd_) in arr.items()}
        g.update({n: A(K.SCALAR, n, ti.i32) for n in ("rx", "ry", "min_d", "bits", "bt", "words", "p1", "p2",
                                                         "adaptive", "none", "paths", "subpixel", "lr",
                                                         "max_diff")})
        g["uniq"] = A(K.SCALAR, "uniq", ti.i64)
        b, used = ti.graph.GraphBuilder(), set()

        def dispatch(kernel, *names):
            used.update(names)
            b.dispatch(kernel, *(g[n] for n in names))

        lines = [f"line{i}" for i in range(len(self.word_lines))]
        if p.cost == "census":
            dispatch(_census, "left", "cl", "rx", "ry")
            dispatch(_census, "right", "cr", "rx", "ry")
            dispatch(_cost_words, "cl", "cr", "cost", "min_d", "bits")
        else:
            dispatch(_intensity_cost_words, "left", "right", "cost", "min_d", "bt")
        aggregate, select = self._words
        dispatch(aggregate, "cost", "left", "lbuf", *lines, "words", "p1", "p2", "adaptive")
        if p.lr_check:
            dispatch(_fill_i32, "rpack", "none")
        dispatch(select, "lbuf", "sel", "k", "rpack", "paths", "words", "min_d", "uniq", "subpixel", "lr")
        last = "sel"
        if p.lr_check:
            dispatch(_unpack_right, "rpack", "dr", "min_d")
            dispatch(_lr_check, "sel", "chk", "k", "dr", "min_d", "max_diff")
            last = "chk"
        if p.median:
            dispatch(_median3, last, "out")
        values = {"left": self._left, "right": self._right, "cost": self.cost, "lbuf": self.lbuf, "sel": self.sel,
                  "k": self.k, "rpack": self.rpack, "dr": self.dr, "chk": self.chk, "out": self.out, "cl": self.cl,
                  "cr": self.cr, "rx": p.census_width // 2, "ry": p.census_height // 2, "min_d": self.min_d,
                  "bits": p.census_bits, "bt": int(p.cost == "bt"), "words": nd // 4, "p1": p.p1, "p2": p.p2,
                  "adaptive": int(p.adaptive_p2), "none": NONE, "paths": len(PATHS[p.paths]),
                  "subpixel": int(p.subpixel), "lr": int(p.lr_check), "max_diff": p.lr_max_diff,
                  "uniq": p.uniqueness_x10000}
        values.update(zip(lines, self.word_lines))
        args = {n: values[n] for n in used}
        self._graph = (key, b.compile(), args)
        return self._graph[1:]

    @property
    def left(self):
        """The left image's int32 (h, w) device buffer, for a producer on the device to write
        (e.g. ``remap`` ``run(dst=plan.left)``): handing it out marks the 16-pixel groups the
        vec layout reads as stale, so the next run() builds them from it."""
        self._stale_groups = True
        return self._left

    @property
    def right(self):
        """The right image's buffer, as ``left``."""
        self._stale_groups = True
        return self._right

    def upload(self, left: np.ndarray, right: np.ndarray) -> None:
        if self.census_groups:
            self.left16.from_numpy(grouped(left))
            self.right16.from_numpy(grouped(right))
        if not self.census_groups or self.params.adaptive_p2:  # else nothing reads them (4.5 ms an image)
            host.from_numpy(self._left, left)
            host.from_numpy(self._right, right)
        self._stale_groups = False

    def run(self) -> None:
        p, nd, vec, w = self.params, self.num_d, self.vec, self.shape[1]
        if self.words and self.words_graph:
            graph, args = self._words_run_graph()
            graph.run(args)
            self._last = self.out if p.median else self.chk if p.lr_check else self.sel
            return
        if p.cost == "census":
            rx, ry = p.census_width // 2, p.census_height // 2
            if self.census_groups and self._stale_groups:  # the images were written on the device
                _to_groups(self._left, self.left16, 0)
                _to_groups(self._right, self.right16, 0)
                self._stale_groups = False
            if self.census_groups:
                _census_groups(self.left16, self.cl, 0, rx, ry)
                _census_groups(self.right16, self.cr, 0, rx, ry)
                _cost_groups(self.cl, self.cr, self.cost, self.min_d // VEC, p.census_bits, 0, self.min_d % VEC)
            else:
                _census(self._left, self.cl, rx, ry)
                _census(self._right, self.cr, rx, ry)
                (_cost_words if self.words else self._cost_kernel)(self.cl, self.cr, self.cost, self.min_d,
                                                                   p.census_bits)
        else:
            kernel = _intensity_cost_words if self.words else _intensity_cost_vec if vec else _intensity_cost
            kernel(self._left, self._right, self.cost, self.min_d, int(p.cost == "bt"))
        for n, (dy, dx, ys, xs, buf) in enumerate(self.lines):  # the first path writes S, the others add
            if self.aggregation == "tile":
                _tiled_aggregate(self.lanes)(self.cost, self._left, self.s, ys, xs, dy, dx, p.p1, p.p2,
                                             int(p.adaptive_p2), int(n > 0))
            elif vec:
                self._vec[0](self.cost, self._left, self.s, ys, xs, nd, dy, dx, p.p1, p.p2, int(p.adaptive_p2),
                             int(n > 0), self.chunks, nd % VEC != 0, dy * w + dx < 0)
            else:
                _aggregate(self.cost, self._left, self.s, buf, ys, xs, dy, dx, p.p1, p.p2, int(p.adaptive_p2),
                           int(n > 0))
        if self.words:
            aggregate, select = self._words
            aggregate(self.cost, self._left, self.lbuf, *self.word_lines, nd // 4, p.p1, p.p2, int(p.adaptive_p2))
            if p.lr_check:
                self.rpack.fill(NONE)
            select(self.lbuf, self.sel, self.k, self.rpack, len(PATHS[p.paths]), nd // 4, self.min_d,
                   p.uniqueness_x10000, int(p.subpixel), int(p.lr_check))
            if p.lr_check:
                _unpack_right(self.rpack, self.dr, self.min_d)
        elif vec:
            self._vec[1](self.s, self.sel, self.k, nd, self.min_d, p.uniqueness_x10000, int(p.subpixel), self.chunks,
                         nd % VEC != 0)
        else:
            _select(self.s, self.sel, self.k, self.min_d, p.uniqueness_x10000, int(p.subpixel))
        last = self.sel
        if p.lr_check:
            if vec:
                self._vec[2](self.s, self.dr, nd, self.min_d, self.chunks, nd % VEC != 0)
            elif not self.words:  # (the words selection offered every cell to its right-view pixel)
                _right_winner(self.s, self.dr, self.min_d)
            _lr_check(self.sel, self.chk, self.k, self.dr, self.min_d, p.lr_max_diff)
            last = self.chk
        if p.median:
            (_median3 if self.is_cuda else _median3_rows)(last, self.out)
            last = self.out
        self._last = last

    def device_disparity(self):
        """The last run's int16 disparity where it was computed (not a copy)."""
        return self._last

    def fetch(self) -> np.ndarray:
        return host.to_numpy(self._last)

    def fetch_stage(self, name: str) -> np.ndarray:
        h, w = self.shape
        if self.words and name == "summed":  # S is never stored: sum the paths' L planes now
            if self.s is None:
                self.s = ti.ndarray(ti.i32, shape=(h, w, self.num_d))
            _sum_words(self.lbuf, self.s, len(PATHS[self.params.paths]), int(self.wide))
        if self.words and name == "cost":  # the uint32 words as (h, w, num_d) bytes (little-endian)
            return self.cost.to_numpy().view("<u1").reshape(h, w, self.num_d)
        table = {"census_left": self.cl, "census_right": self.cr, "cost": self.cost, "summed": self.s,
                 "selected": self.sel, "right": self.dr, "checked": self.chk if self.params.lr_check else self.sel,
                 "disparity16": self._last}
        out = table[name].to_numpy()
        if self.census_groups and name in ("census_left", "census_right"):  # (h, groups, 16) -> (h, w)
            out = np.ascontiguousarray(out.reshape(out.shape[0], -1)[:, :self.shape[1]])
        if self.vec and name in ("cost", "summed"):  # (h, w, chunks, 16) -> (h, w, num_d)
            out = np.ascontiguousarray(out.reshape(*out.shape[:2], -1)[:, :, :self.num_d], dtype=np.int32 if name == "summed" else None)
        return out
