"""Taichi SGM stages (CPU: all hardware threads; CUDA). Same integer arithmetic as _numpy.py.

Parallelism: census, cost, selection and median per pixel; aggregation per path line (each
line walked serially, its previous costs in a scratch row) or, on CUDA, a block per line and a
lane per disparity (the previous costs in block-shared memory, their minimum by a shared-memory
tree reduction), as Warp's tiled kernel. On the CPU the default ("vec") stores the cost and
summed volumes as 16-disparity vectors, which LLVM turns into SSE code (see _aggregate_vec).
"""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels.sgm._lines import path_starts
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
        py = y
        px = x
        y += dy
        x += dx
        while 0 <= y < h and 0 <= x < w:
            p2e = p2
            if adaptive != 0:
                p2e = ti.max(p1, p2 // ti.max(ti.abs(img[y, x] - img[py, px]), 1))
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
            py = y
            px = x
            y += dy
            x += dx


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
            py = y
            px = x
            y += dy
            x += dx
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
                p2e = p2
                if adaptive != 0:
                    p2e = ti.max(p1, p2 // ti.max(ti.abs(img[y, x] - img[py, px]), 1))
                if k < nd:
                    cand = ti.min(ti.min(v, lm + p1), ti.min(ln + p1, minp + p2e))
                    v = ti.cast(cost[y, x, k], ti.i32) + cand - minp
                    s[y, x, k] = v + accumulate * s[y, x, k]
                ti.simt.block.sync()  # every lane has read prev and red[0] before the next step writes them
                py = y
                px = x
                y += dy
                x += dx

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


@ti.kernel
def _median3(src: _i16_2, dst: _i16_2):
    h, w = src.shape[0], src.shape[1]
    for y, x in ti.ndrange(h, w):
        # The median of 9 is the value with at most 4 smaller and at least 5 no larger.
        med = ti.i32(0)
        for i in range(9):
            vi = ti.cast(src[ti.min(ti.max(y + i // 3 - 1, 0), h - 1), ti.min(ti.max(x + i % 3 - 1, 0), w - 1)], ti.i32)
            less = 0
            leq = 0
            for j in range(9):
                vj = ti.cast(src[ti.min(ti.max(y + j // 3 - 1, 0), h - 1), ti.min(ti.max(x + j % 3 - 1, 0), w - 1)], ti.i32)
                if vj < vi:
                    less += 1
                if vj <= vi:
                    leq += 1
            if less <= 4 and leq >= 5:
                med = vi
        dst[y, x] = ti.cast(med, ti.i16)


# ------------------------------------------------------------------ the "vec" layout (CPU)
# Taichi's CPU code is scalar, except that LLVM's SLP vectoriser packs the lanes of a vector
# value loaded and stored whole: an ndarray of 16-lane vectors (the disparities of a pixel in
# 16-wide chunks) gets SSE code, and the same loop over scalar elements does not (each scalar
# store makes LLVM reload the array's pointer and shape, so no two accesses pack). Measured on
# Motorcycle at 64 disparities (2-core VM, both threads): 8 paths 0.92-1.0 s in the line kernel,
# 0.18-0.19 s here (each chunk order following the line's direction through memory).
VEC = 16  # disparities a vector: the widest that stayed fast (8: 0.37 s, 32: 0.34 s)
_vu8_3 = ti.types.ndarray(dtype=ti.types.vector(VEC, ti.u8), ndim=3)
_vi32_3 = ti.types.ndarray(dtype=ti.types.vector(VEC, ti.i32), ndim=3)
_vi32_2 = ti.types.ndarray(dtype=ti.types.vector(VEC, ti.i32), ndim=2)


@ti.func
def _lanes(c):
    """The disparity indices k of chunk c's lanes."""
    return ti.Vector([c * VEC + lane for lane in ti.static(range(VEC))])


@ti.kernel
def _cost_vec(cl: _u64_2, cr: _u64_2, cost: _vu8_3, min_d: ti.i32, bits: ti.i32):
    """_cost into 16-disparity chunks (lanes past num_d hold the costs of the disparities past
    it: the aggregation masks them)."""
    h, w, nc = cost.shape[0], cost.shape[1], cost.shape[2]
    for y, x in ti.ndrange(h, w):
        c = cl[y, x]
        for j in range(nc):
            xr0 = x - (min_d + j * VEC)
            cost[y, x, j] = ti.Vector([_census_value(c, cr, y, xr0 - lane, bits) for lane in ti.static(range(VEC))], ti.u8)


@ti.kernel
def _intensity_cost_vec(left: _i32_2, right: _i32_2, cost: _vu8_3, min_d: ti.i32, bt: ti.i32):
    h, w, nc = cost.shape[0], cost.shape[1], cost.shape[2]
    for y, x in ti.ndrange(h, w):
        for j in range(nc):
            xr0 = x - (min_d + j * VEC)
            cost[y, x, j] = ti.Vector([_intensity_value(left, right, y, x, xr0 - lane, bt)
                                       for lane in ti.static(range(VEC))], ti.u8)


@ti.kernel
def _aggregate_vec(
    cost: _vu8_3, img: _i32_2, s: _vi32_3, buf: _vi32_2, ys: _i32_1, xs: _i32_1, nd: ti.i32,
    dy: ti.i32, dx: ti.i32, p1: ti.i32, p2: ti.i32, adaptive: ti.i32, accumulate: ti.i32,
    ragged: ti.template(), backward: ti.template(),
):
    """_aggregate on 16-disparity chunks: L(p - r, k - 1) and L(p - r, k + 1) are the chunk's
    previous costs shifted a lane, the shifted-in lanes carried from the neighbouring chunks
    (BIG past either end). ``ragged`` (num_d not a multiple of 16): lanes past num_d held at BIG
    in L, so they are never a neighbour's candidate nor a minimum, and 0 in S. ``backward``
    (a path walking towards lower addresses): the chunks taken last to first, so that every
    access runs the way the line does (the other order measured 2-3x slower on those paths)."""
    h, w, nc = cost.shape[0], cost.shape[1], cost.shape[2]
    for i in range(ys.shape[0]):
        y = ys[i]
        x = xs[i]
        minp = BIG
        for jj in range(nc):  # the path starts here: L = C
            j = nc - 1 - jj if ti.static(backward) else jj
            v = ti.cast(cost[y, x, j], ti.i32)
            if ti.static(ragged):
                v = ti.select(_lanes(j) < nd, v, BIG)
            buf[i, j] = v
            sv = v + accumulate * s[y, x, j]
            if ti.static(ragged):
                sv = ti.select(_lanes(j) < nd, sv, 0)
            s[y, x, j] = sv
            minp = ti.min(minp, v.min())
        py = y
        px = x
        y += dy
        x += dx
        while 0 <= y < h and 0 <= x < w:
            p2e = p2
            if adaptive != 0:
                p2e = ti.max(p1, p2 // ti.max(ti.abs(img[y, x] - img[py, px]), 1))
            jump = minp + p2e
            new_min = BIG
            carry = BIG  # the chunk taken before's edge lane (its previous cost), BIG at the end
            cur = buf[i, nc - 1 if ti.static(backward) else 0]
            for jj in range(nc):
                j = nc - 1 - jj if ti.static(backward) else jj
                ahead = j - 1 if ti.static(backward) else j + 1
                nxt = cur
                edge = BIG  # the next chunk's edge lane (its previous cost, read before it is overwritten)
                if 0 <= ahead < nc:
                    nxt = buf[i, ahead]
                    edge = nxt[VEC - 1] if ti.static(backward) else nxt[0]
                below = edge if ti.static(backward) else carry  # L(q, k - 1) of lane 0
                above = carry if ti.static(backward) else edge  # L(q, k + 1) of the last lane
                lm = ti.Vector([below] + [cur[lane] for lane in ti.static(range(VEC - 1))])
                ln = ti.Vector([cur[lane + 1] for lane in ti.static(range(VEC - 1))] + [above])
                cand = ti.min(ti.min(cur, lm + p1), ti.min(ln + p1, jump))
                v = ti.cast(cost[y, x, j], ti.i32) + cand - minp
                if ti.static(ragged):
                    v = ti.select(_lanes(j) < nd, v, BIG)
                carry = cur[0] if ti.static(backward) else cur[VEC - 1]
                buf[i, j] = v
                sv = v + accumulate * s[y, x, j]
                if ti.static(ragged):
                    sv = ti.select(_lanes(j) < nd, sv, 0)
                s[y, x, j] = sv
                new_min = ti.min(new_min, v.min())
                cur = nxt
            minp = new_min
            py = y
            px = x
            y += dy
            x += dx


@ti.kernel
def _select_vec(s: _vi32_3, disp: _i16_2, kout: _i32_2, nd: ti.i32, min_d: ti.i32, uniq: ti.i64, subpixel: ti.i32):
    """_select over 16-disparity chunks in whole-vector operations: the minimum, the first
    disparity holding it, its neighbours' sums and the best outside them, each a minimum over
    the chunks of a lane-wise select (BIG where a lane does not qualify)."""
    h, w, nc = s.shape[0], s.shape[1], s.shape[2]
    for y, x in ti.ndrange(h, w):
        m = ti.Vector([BIG] * VEC)
        for j in range(nc):
            m = ti.min(m, ti.select(_lanes(j) < nd, s[y, x, j], BIG))
        best = m.min()
        kv = ti.Vector([BIG] * VEC)
        for j in range(nc):
            k = _lanes(j)
            kv = ti.min(kv, ti.select((k < nd) & (s[y, x, j] == best), k, BIG))
        kb = kv.min()
        sp = ti.Vector([BIG] * VEC)
        sn = ti.Vector([BIG] * VEC)
        sec = ti.Vector([BIG] * VEC)
        for j in range(nc):
            k = _lanes(j)
            v = s[y, x, j]
            sp = ti.min(sp, ti.select(k == kb - 1, v, BIG))
            sn = ti.min(sn, ti.select(k == kb + 1, v, BIG))
            sec = ti.min(sec, ti.select((k < nd) & ((k < kb - 1) | (k > kb + 1)), v, BIG))
        second = sec.min()
        d16 = (min_d + kb) * DISP_SCALE
        if subpixel != 0 and 0 < kb < nd - 1:
            d16 += subpixel_offset16(sp.min(), sn.min(), best)
        if ti.cast(best, ti.i64) * 10000 > ti.cast(second, ti.i64) * uniq:
            d16 = (min_d - 1) * DISP_SCALE
        disp[y, x] = ti.cast(d16, ti.i16)
        kout[y, x] = kb


@ti.kernel
def _right_winner_vec(s: _vi32_3, dr: _i32_2, nd: ti.i32, min_d: ti.i32):
    h, w, nc = s.shape[0], s.shape[1], s.shape[2]
    for y, xr in ti.ndrange(h, w):
        best = NONE
        kb = 0
        for j in range(nc):
            for lane in ti.static(range(VEC)):
                k = j * VEC + lane
                x = xr + min_d + k
                if k < nd and 0 <= x < w:
                    v = s[y, x, j][lane]
                    if v < best:
                        best = v
                        kb = k
        dr[y, xr] = min_d + kb


class SGMPlan:
    """Device buffers for one image size and disparity range; ``run`` launches every stage.

    ``aggregation``: ``"line"`` (one thread walks each path line), ``"vec"`` (CPU only: the
    line walk on 16-disparity vectors, the cost and summed volumes stored as such), ``"tile"``
    (CUDA only: a block per line, a lane per disparity, at most 1024 disparities) or
    ``"auto"``: tile on CUDA, vec on the CPU.
    """

    def __init__(self, rt, shape, min_d: int, num_d: int, params: SGMParams, aggregation: str = "auto"):
        h, w = shape
        if aggregation == "auto":
            aggregation = ("tile" if num_d <= MAX_TILE_LANES else "line") if rt.is_cuda else "vec"
        if aggregation not in ("line", "vec", "tile"):
            raise ValueError(f"aggregation must be 'auto', 'line', 'vec' or 'tile', got {aggregation!r}")
        if aggregation == "tile" and not rt.is_cuda:
            raise ValueError("tile aggregation needs CUDA: Taichi has block-shared arrays on CUDA only")
        if aggregation == "vec" and rt.is_cuda:
            raise ValueError("vec aggregation is for the CPU (LLVM's SSE vectoriser): on CUDA use 'tile' or 'line'")
        if aggregation == "tile" and num_d > MAX_TILE_LANES:
            raise ValueError(f"tile aggregation takes at most {MAX_TILE_LANES} disparities, got {num_d}")
        self.aggregation = aggregation
        self.lanes = 1 << max(5, (num_d - 1).bit_length())  # a power of two for the tree reduction
        self.shape, self.min_d, self.num_d, self.params = shape, min_d, num_d, params
        self._cost_kernel = _cost_cells if rt.is_cuda else _cost
        nd = num_d
        self.left = ti.ndarray(ti.i32, shape=(h, w))
        self.right = ti.ndarray(ti.i32, shape=(h, w))
        self.cl = ti.ndarray(ti.u64, shape=(h, w))
        self.cr = ti.ndarray(ti.u64, shape=(h, w))
        self.vec = aggregation == "vec"
        if self.vec:
            nc = -(-nd // VEC)
            self.cost = ti.ndarray(ti.types.vector(VEC, ti.u8), shape=(h, w, nc))
            self.s = ti.ndarray(ti.types.vector(VEC, ti.i32), shape=(h, w, nc))
        else:
            self.cost = ti.ndarray(ti.u8, shape=(h, w, nd))
            self.s = ti.ndarray(ti.i32, shape=(h, w, nd))
        self.k = ti.ndarray(ti.i32, shape=(h, w))
        self.dr = ti.ndarray(ti.i32, shape=(h, w))
        self.sel = ti.ndarray(ti.i16, shape=(h, w))
        self.chk = ti.ndarray(ti.i16, shape=(h, w))
        self.out = ti.ndarray(ti.i16, shape=(h, w))
        self.lines = []
        for dy, dx in PATHS[params.paths]:
            ys, xs = path_starts(h, w, dy, dx)
            tys, txs = ti.ndarray(ti.i32, shape=ys.shape), ti.ndarray(ti.i32, shape=xs.shape)
            tys.from_numpy(ys)
            txs.from_numpy(xs)
            buf = None  # the line scratch: each line's previous costs
            if aggregation == "line":
                buf = ti.ndarray(ti.i32, shape=(ys.shape[0], nd))
            elif self.vec:
                buf = ti.ndarray(ti.types.vector(VEC, ti.i32), shape=(ys.shape[0], nc))
            self.lines.append((dy, dx, tys, txs, buf))

    def upload(self, left: np.ndarray, right: np.ndarray) -> None:
        self.left.from_numpy(left.astype(np.int32))
        self.right.from_numpy(right.astype(np.int32))

    def run(self) -> None:
        p, nd, vec, w = self.params, self.num_d, self.vec, self.shape[1]
        if p.cost == "census":
            rx, ry = p.census_width // 2, p.census_height // 2
            _census(self.left, self.cl, rx, ry)
            _census(self.right, self.cr, rx, ry)
            (_cost_vec if vec else self._cost_kernel)(self.cl, self.cr, self.cost, self.min_d, p.census_bits)
        else:
            (_intensity_cost_vec if vec else _intensity_cost)(self.left, self.right, self.cost, self.min_d,
                                                              int(p.cost == "bt"))
        for n, (dy, dx, ys, xs, buf) in enumerate(self.lines):  # the first path writes S, the others add
            if self.aggregation == "tile":
                _tiled_aggregate(self.lanes)(self.cost, self.left, self.s, ys, xs, dy, dx, p.p1, p.p2,
                                             int(p.adaptive_p2), int(n > 0))
            elif vec:
                _aggregate_vec(self.cost, self.left, self.s, buf, ys, xs, nd, dy, dx, p.p1, p.p2, int(p.adaptive_p2),
                               int(n > 0), nd % VEC != 0, dy * w + dx < 0)
            else:
                _aggregate(self.cost, self.left, self.s, buf, ys, xs, dy, dx, p.p1, p.p2, int(p.adaptive_p2),
                           int(n > 0))
        if vec:
            _select_vec(self.s, self.sel, self.k, nd, self.min_d, p.uniqueness_x10000, int(p.subpixel))
        else:
            _select(self.s, self.sel, self.k, self.min_d, p.uniqueness_x10000, int(p.subpixel))
        last = self.sel
        if p.lr_check:
            if vec:
                _right_winner_vec(self.s, self.dr, nd, self.min_d)
            else:
                _right_winner(self.s, self.dr, self.min_d)
            _lr_check(self.sel, self.chk, self.k, self.dr, self.min_d, p.lr_max_diff)
            last = self.chk
        if p.median:
            _median3(last, self.out)
            last = self.out
        self._last = last

    def device_disparity(self):
        """The last run's int16 disparity where it was computed (not a copy)."""
        return self._last

    def fetch(self) -> np.ndarray:
        return self._last.to_numpy()

    def fetch_stage(self, name: str) -> np.ndarray:
        table = {"census_left": self.cl, "census_right": self.cr, "cost": self.cost, "summed": self.s,
                 "selected": self.sel, "right": self.dr, "checked": self.chk if self.params.lr_check else self.sel,
                 "disparity16": self._last}
        out = table[name].to_numpy()
        if self.vec and name in ("cost", "summed"):  # (h, w, chunks, 16) -> (h, w, num_d)
            out = np.ascontiguousarray(out.reshape(*out.shape[:2], -1)[:, :, :self.num_d])
        return out
