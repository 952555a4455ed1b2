"""Warp SGM stages (CPU: one thread; CUDA). Same integer arithmetic as _numpy.py.

Parallelism: census, cost, selection and median per pixel; aggregation per path line (each
line walked serially, its previous costs in a scratch row). On CUDA the default is the lanes
layout: every path's lines in one launch, a 32-lane block per line, each path's costs kept
apart, then sum, winner and right-view winner in one pass with a 32-lane block per pixel
(``_lane_aggregate``, ``_lane_select``; see SGMPlan), the frame replayed as a CUDA graph.
"""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

from typing import Any

import numpy as np

from hpec.backends import import_warp
from hpec.kernels.sgm._lines import all_path_lines, path_starts
from hpec.kernels.sgm.params import DISP_SCALE, PATHS, SGMParams

wp = import_warp()

BIG = wp.constant(1 << 28)
NONE = wp.constant(2**31 - 1)  # "no cell" in the right winner: above any int32 sum (BM's can pass BIG)
SCALE = wp.constant(DISP_SCALE)


@wp.func
def _clamp(v: int, lo: int, hi: int):
    return wp.min(wp.max(v, lo), hi)


@wp.kernel
def _census(img: wp.array2d(dtype=wp.int32), out: wp.array2d(dtype=wp.uint64), rx: int, ry: int):
    y, x = wp.tid()
    h = img.shape[0]
    w = img.shape[1]
    c = img[y, x]
    code = wp.uint64(0)
    one = wp.uint64(1)
    zero = wp.uint64(0)
    for dy in range(-ry, ry + 1):
        for dx in range(-rx, rx + 1):
            if dy != 0 or dx != 0:
                v = img[_clamp(y + dy, 0, h - 1), _clamp(x + dx, 0, w - 1)]
                bit = zero
                if v < c:
                    bit = one
                code = (code << one) | bit
    out[y, x] = code


@wp.kernel
def _cost(cl: wp.array2d(dtype=wp.uint64), cr: wp.array2d(dtype=wp.uint64), cost: wp.array3d(dtype=wp.uint8),
          min_d: int, bits: int, kchunk: int):
    # kchunk disparities a thread: 1 on a GPU (neighbouring threads' writes coalesce), all of
    # them on the CPU (Warp's CPU launch costs ~50 ns a thread, more than a cell's work)
    y, x, kk = wp.tid()
    w = cl.shape[1]
    c = cl[y, x]
    for k in range(kk * kchunk, wp.min(kk * kchunk + kchunk, cost.shape[2])):
        xr = x - (min_d + k)
        v = bits
        if xr >= 0 and xr < w:
            v = int(wp.bit_count(c ^ cr[y, xr]))
        cost[y, x, k] = wp.uint8(v)


@wp.kernel(enable_backward=False)
def _cost4(cl: wp.array2d(dtype=wp.uint64), cr: wp.array2d(dtype=wp.uint64), cost4: wp.array3d(dtype=wp.uint32),
           min_d: int, bits: int):
    # CUDA: four disparities a thread, stored as one uint32 word of the uint8 cost volume
    # (little-endian: disparity 4 q + b in byte b), a quarter of the threads and 4-byte stores
    y, x, q = wp.tid()
    w = cl.shape[1]
    c = cl[y, x]
    word = wp.uint32(0)
    for b in range(4):
        xr = x - (min_d + q * 4 + b)
        v = bits
        if xr >= 0 and xr < w:
            v = int(wp.bit_count(c ^ cr[y, xr]))
        word = word | (wp.uint32(v) << wp.uint32(8 * b))
    cost4[y, x, q] = word


@wp.func
def _half_min(img: wp.array2d(dtype=wp.int32), y: int, x: int):
    """Doubled min of a pixel and its half-way neighbours (BT), border replicated."""
    w = img.shape[1]
    c = img[y, x]
    return wp.min(wp.min(2 * c, c + img[y, wp.max(x - 1, 0)]), c + img[y, wp.min(x + 1, w - 1)])


@wp.func
def _half_max(img: wp.array2d(dtype=wp.int32), y: int, x: int):
    w = img.shape[1]
    c = img[y, x]
    return wp.max(wp.max(2 * c, c + img[y, wp.max(x - 1, 0)]), c + img[y, wp.min(x + 1, w - 1)])


@wp.kernel
def _intensity_cost(left: wp.array2d(dtype=wp.int32), right: wp.array2d(dtype=wp.int32),
                    cost: wp.array3d(dtype=wp.uint8), min_d: int, bt: int, kchunk: int):
    y, x, kk = wp.tid()  # kchunk disparities a thread, as _cost
    w = left.shape[1]
    for k in range(kk * kchunk, wp.min(kk * kchunk + kchunk, cost.shape[2])):
        xr = x - (min_d + k)
        v = int(255)
        if xr >= 0 and xr < w:
            il = left[y, x]
            ir = right[y, xr]
            if bt == 0:
                v = wp.abs(il - ir)
            else:
                d_lr = wp.max(0, wp.max(2 * il - _half_max(right, y, xr), _half_min(right, y, xr) - 2 * il))
                d_rl = wp.max(0, wp.max(2 * ir - _half_max(left, y, x), _half_min(left, y, x) - 2 * ir))
                v = (wp.min(d_lr, d_rl) + 1) // 2
            v = wp.min(v, 255)
        cost[y, x, k] = wp.uint8(v)


@wp.kernel
def _aggregate(cost: wp.array3d(dtype=wp.uint8), img: wp.array2d(dtype=wp.int32), s: wp.array3d(dtype=wp.int32),
               buf: wp.array2d(dtype=wp.int32), ys: wp.array(dtype=wp.int32), xs: wp.array(dtype=wp.int32),
               dy: int, dx: int, p1: int, p2: int, adaptive: int, accumulate: int):
    i = wp.tid()
    h = cost.shape[0]
    w = cost.shape[1]
    nd = cost.shape[2]
    y = ys[i]
    x = xs[i]
    minp = int(BIG)
    for k in range(nd):  # the path starts here: L = C
        v = int(cost[y, x, k])
        buf[i, k] = v
        s[y, x, k] = v + accumulate * s[y, x, k]
        minp = wp.min(minp, v)
    py = y
    px = x
    y = y + dy
    x = x + dx
    while y >= 0 and y < h and x >= 0 and x < w:
        p2e = p2
        if adaptive != 0:
            p2e = wp.max(p1, p2 // wp.max(wp.abs(img[y, x] - img[py, px]), 1))
        prev_dm1 = int(BIG)  # L(q, k - 1) before this pixel overwrote it
        new_min = int(BIG)
        for k in range(nd):
            lp = buf[i, k]
            lnext = int(BIG)
            if k + 1 < nd:
                lnext = buf[i, k + 1]
            cand = wp.min(wp.min(lp, prev_dm1 + p1), wp.min(lnext + p1, minp + p2e))
            v = int(cost[y, x, k]) + cand - minp
            prev_dm1 = lp
            buf[i, k] = v
            s[y, x, k] = v + accumulate * s[y, x, k]
            new_min = wp.min(new_min, v)
        minp = new_min
        py = y
        px = x
        y = y + dy
        x = x + dx


@wp.func
def subpixel_offset16(sp: int, sn: int, best: int):
    """As _numpy.subpixel_offset16 (its numerator is never negative), in 64-bit."""
    a = wp.int64(sp)
    b = wp.int64(sn)
    denom2 = wp.max(a + b - wp.int64(2) * wp.int64(best), wp.int64(1))
    # 16 = DISP_SCALE (a Warp constant would not mix with int64 here)
    return wp.int32(((a - b) * wp.int64(16) + wp.int64(17) * denom2) // (wp.int64(2) * denom2) - wp.int64(8))


_TILED: dict = {}


def _tiled_aggregate(block_dim: int):
    """Aggregation with one block per path line and one lane per disparity (block_dim lanes,
    lanes >= nd idle): each step shares the previous costs through a tile, takes their minimum
    with a block reduction and reads the k +- 1 neighbours from it. Meant for GPUs, where the
    per-line kernel above leaves most of the chip idle; same arithmetic, same results."""
    if block_dim in _TILED:
        return _TILED[block_dim]

    @wp.kernel(module="unique")
    def agg(cost: wp.array3d(dtype=wp.uint8), img: wp.array2d(dtype=wp.int32), s: wp.array3d(dtype=wp.int32),
            ys: wp.array(dtype=wp.int32), xs: wp.array(dtype=wp.int32),
            dy: int, dx: int, p1: int, p2: int, adaptive: int, accumulate: int):
        i, k = wp.tid()
        h = cost.shape[0]
        w = cost.shape[1]
        nd = cost.shape[2]
        y = ys[i]
        x = xs[i]
        live = k < nd
        v = int(BIG)
        if live:
            v = int(cost[y, x, k])
            s[y, x, k] = v + accumulate * s[y, x, k]
        py = y
        px = x
        y = y + dy
        x = x + dx
        # (y, x) is the same in every lane, so every lane takes the same number of steps and
        # reaches each cooperative tile operation together.
        while y >= 0 and y < h and x >= 0 and x < w:
            t = wp.tile(v)
            minp = wp.tile_min(t)[0]
            lm = wp.tile_extract(t, wp.max(k - 1, 0))
            ln = wp.tile_extract(t, wp.min(k + 1, block_dim - 1))
            if k == 0:
                lm = int(BIG)
            if k + 1 >= nd:
                ln = int(BIG)
            p2e = p2
            if adaptive != 0:
                p2e = wp.max(p1, p2 // wp.max(wp.abs(img[y, x] - img[py, px]), 1))
            if live:
                cand = wp.min(wp.min(v, lm + p1), wp.min(ln + p1, minp + p2e))
                v = int(cost[y, x, k]) + cand - minp
                s[y, x, k] = v + accumulate * s[y, x, k]
            py = y
            px = x
            y = y + dy
            x = x + dx

    _TILED[block_dim] = agg
    return agg


WARP = 32  # lanes of one CUDA warp
_FULL = "0xffffffffu"


def _native(cuda: str):
    # CUDA warp intrinsics; the CPU build gets an identity so the module still compiles there,
    # and SGMPlan refuses the shuffle layout on the CPU
    return f"#if defined(__CUDA_ARCH__)\n{cuda}\n#else\nreturn v;\n#endif\n"


@wp.func_native(_native(f"return __shfl_sync({_FULL}, v, src);"))
def _shfl_from(v: int, src: int) -> int: ...


@wp.func_native(_native(f"return __reduce_min_sync({_FULL}, v);"))
def _warp_min(v: int) -> int: ...


@wp.func
def _item_lane(tid: int):
    # (item, lane) of a thread in a launch of 32 threads an item (a line or a pixel), the 32 in
    # one block or CUDA warp
    i = tid // WARP
    return i, tid - i * WARP


_LANES: dict = {}


def _lane_aggregate(ch: int, ltype, shfl: bool = False):
    """Aggregation of every path at once, one 32-lane block (a CUDA warp) per path line: lane l
    holds disparities k = 32 j + l (j < ``ch``), so each step's loads and stores of a pixel's
    costs are contiguous across lanes. Each step takes the previous costs' minimum and the
    k +- 1 neighbours (k - 1 of lane 0 is lane 31's previous register, k + 1 of lane 31 lane 0's
    next) from one tile, or with ``shfl`` by warp intrinsics (no barriers, no shared memory;
    CUDA only, sm_80+ for ``__reduce_min_sync``). Each line writes its own path's L (``ltype``,
    uint8 where C + P2 fits, else uint16) to ``lbuf[path]``. The next pixel's costs are loaded
    before the step's cooperative operations, so their latency overlaps them. Launch with
    ``dim = lines * 32, block_dim = 32``. Same arithmetic as the line kernel, same results."""
    key = (ch, ltype, shfl)
    if key in _LANES:
        return _LANES[key]
    vec = wp.types.vector(length=ch, dtype=wp.int32)

    @wp.kernel(module="unique", enable_backward=False)
    def agg(cost: wp.array3d(dtype=wp.uint8), img: wp.array2d(dtype=wp.int32), lbuf: wp.array4d(dtype=ltype),
            ys: wp.array(dtype=wp.int32), xs: wp.array(dtype=wp.int32), dys: wp.array(dtype=wp.int32),
            dxs: wp.array(dtype=wp.int32), pis: wp.array(dtype=wp.int32), p1: int, p2: int, adaptive: int):
        i, lane = _item_lane(wp.tid())
        h = cost.shape[0]
        w = cost.shape[1]
        nd = cost.shape[2]
        y = ys[i]
        x = xs[i]
        dy = dys[i]
        dx = dxs[i]
        pi = pis[i]
        v = vec()
        for j in range(ch):  # the path starts here: L = C
            k = j * WARP + lane
            c = int(BIG)
            if k < nd:
                c = int(cost[y, x, k])
                lbuf[pi, y, x, k] = ltype(c)
            v[j] = c
        py = y
        px = x
        y = y + dy
        x = x + dx
        inside = y >= 0 and y < h and x >= 0 and x < w
        nxt = vec()
        if inside:
            for j in range(ch):
                k = j * WARP + lane
                if k < nd:
                    nxt[j] = int(cost[y, x, k])
        up = vec()
        dn = vec()
        # (y, x) is the same in every lane: every lane takes the same steps and reaches each
        # cooperative operation (tile or intrinsic) together.
        while inside:
            cur = nxt
            ny = y + dy
            nx = x + dx
            ahead = ny >= 0 and ny < h and nx >= 0 and nx < w
            if ahead:  # prefetch the next pixel's costs
                for j in range(ch):
                    k = j * WARP + lane
                    if k < nd:
                        nxt[j] = int(cost[ny, nx, k])
            if wp.static(shfl):
                # k - 1 and k + 1 by two rotations a register: lane l reads lane l - 1 (lane 0
                # reads lane 31, which sends its register j - 1, i.e. k - 1 of lane 0) and lane
                # l + 1 (lane 31 reads lane 0's register j + 1); BIG past either end
                m = v[0]
                for j in range(ch):
                    m = wp.min(m, v[j])
                    su = v[j]
                    sd = v[j]
                    if lane == WARP - 1:
                        su = int(BIG)
                        if j > 0:
                            su = v[wp.max(j - 1, 0)]
                    if lane == 0:
                        sd = int(BIG)
                        if j + 1 < ch:
                            sd = v[wp.min(j + 1, ch - 1)]
                    up[j] = _shfl_from(su, (lane + WARP - 1) % WARP)
                    dn[j] = _shfl_from(sd, (lane + 1) % WARP)
                minp = _warp_min(m)
            else:
                t = wp.tile(v)  # shape (ch, 32): t[j, l] = L(previous pixel, 32 j + l)
                minp = wp.tile_min(t)[0]
            p2e = p2
            if adaptive != 0:
                p2e = wp.max(p1, p2 // wp.max(wp.abs(img[y, x] - img[py, px]), 1))
            for j in range(ch):
                k = j * WARP + lane
                if k < nd:
                    lm = int(BIG)
                    ln = int(BIG)
                    if wp.static(shfl):
                        lm = up[j]
                        if k + 1 < nd:
                            ln = dn[j]
                    else:
                        if lane > 0:
                            lm = wp.tile_extract(t, j, lane - 1)
                        elif j > 0:
                            lm = wp.tile_extract(t, j - 1, WARP - 1)
                        if k + 1 < nd:
                            if lane < WARP - 1:
                                ln = wp.tile_extract(t, j, lane + 1)
                            else:
                                ln = wp.tile_extract(t, j + 1, 0)
                    cand = wp.min(wp.min(v[j], lm + p1), wp.min(ln + p1, minp + p2e))
                    e = cur[j] + cand - minp
                    v[j] = e
                    lbuf[pi, y, x, k] = ltype(e)
            py = y
            px = x
            y = ny
            x = nx
            inside = ahead

    _LANES[key] = agg
    return agg


_WORDS: dict = {}


# a word of a flat uint32 array by raw pointer (Warp's subscripts add a negative-index wrap and a
# runtime stride multiply to every access; these indices are never negative and the array is
# contiguous)
@wp.func_native("return a.data[i];")
def _ld32(a: wp.array(dtype=wp.uint32), i: int) -> wp.uint32: ...


@wp.func_native("a.data[i] = v;")
def _st32(a: wp.array(dtype=wp.uint32), i: int, v: wp.uint32): ...


def _word_aggregate(nw: int, ltype, shfl: bool = False):
    """The lanes layout's aggregation with each lane holding *consecutive* disparities: lane l
    holds the costs of the pixel's 32-bit words l nw .. l nw + nw - 1 (disparities
    k = 4 (l nw + q) + b, b < 4), so a step loads ``nw`` words a lane (one 128-byte transaction a
    warp at 128 disparities), finds the k +- 1 neighbours in its own registers except at its two
    ends (one value from each neighbouring lane: two shuffles a step instead of two a register),
    and stores its L as whole words (uint8 ``ltype``: 4 a word; uint16: 2). The cost volume and
    ``lbuf`` are passed as flat uint32 views of the same memory, indexed by a running pixel
    index instead of 3-D / 4-D subscripts. With ``shfl`` the minimum and neighbours are warp
    intrinsics (CUDA), without a tile (Warp's CPU blocks too). Needs ``num_d % 4 == 0``; launch
    with ``dim = lines * 32``. Same arithmetic as the line kernel, same results."""
    key = (nw, ltype, shfl)
    if key in _WORDS:
        return _WORDS[key]
    g = 4 * nw  # disparities a lane
    vec = wp.types.vector(length=g, dtype=wp.int32)
    raw = wp.types.vector(length=nw, dtype=wp.uint32)
    wide = ltype == wp.uint16
    lw = 2 if wide else 1  # L words a cost word

    @wp.func
    def _byte(word: wp.uint32, b: int):
        # byte b of a cost word: the cost of disparity 4 word + b
        return int((word >> wp.uint32(8 * b)) & wp.uint32(0xFF))

    @wp.func
    def _load(cost: wp.array(dtype=wp.uint32), base: int, w0: int, words: int):
        r = raw()
        for q in range(nw):
            if w0 + q < words:
                r[q] = _ld32(cost, base + w0 + q)
        return r

    @wp.func
    def _store(lbuf: wp.array(dtype=wp.uint32), base: int, w0: int, words: int, v: vec):
        # v's valid words into lbuf from L word index base (the pixel's first L word)
        for q in range(nw):
            if w0 + q < words:
                if wp.static(wide):
                    a = base + 2 * (w0 + q)
                    _st32(lbuf, a, wp.uint32(v[4 * q]) | (wp.uint32(v[4 * q + 1]) << wp.uint32(16)))
                    _st32(lbuf, a + 1, wp.uint32(v[4 * q + 2]) | (wp.uint32(v[4 * q + 3]) << wp.uint32(16)))
                else:
                    _st32(lbuf, base + w0 + q, wp.uint32(v[4 * q]) | (wp.uint32(v[4 * q + 1]) << wp.uint32(8))
                          | (wp.uint32(v[4 * q + 2]) << wp.uint32(16)) | (wp.uint32(v[4 * q + 3]) << wp.uint32(24)))

    @wp.kernel(module="unique", enable_backward=False)
    def agg(cost: wp.array(dtype=wp.uint32), img: wp.array2d(dtype=wp.int32), lbuf: wp.array(dtype=wp.uint32),
            ys: wp.array(dtype=wp.int32), xs: wp.array(dtype=wp.int32), dys: wp.array(dtype=wp.int32),
            dxs: wp.array(dtype=wp.int32), pis: wp.array(dtype=wp.int32), words: int, p1: int, p2: int,
            adaptive: int):
        i, lane = _item_lane(wp.tid())
        h = img.shape[0]
        w = img.shape[1]
        y = ys[i]
        x = xs[i]
        dy = dys[i]
        dx = dxs[i]
        w0 = lane * nw
        src_up = (lane + WARP - 1) & (WARP - 1)  # the lanes a shuffle reads
        src_dn = (lane + 1) & (WARP - 1)
        # the line's pixels, counted once (no bounds test a step)
        n = h + w
        if dy > 0:
            n = wp.min(n, h - y)
        elif dy < 0:
            n = wp.min(n, y + 1)
        if dx > 0:
            n = wp.min(n, w - x)
        elif dx < 0:
            n = wp.min(n, x + 1)
        lpix = words * lw  # L words a pixel
        step = dy * w + dx
        cstep = step * words  # cost words from one pixel to the next
        lstep = step * lpix
        pix = y * w + x
        co = pix * words  # the pixel's first cost word, and its first L word in path pis[i]
        lo = (pis[i] * h * w + pix) * lpix
        v = vec()
        r = _load(cost, co, w0, words)
        for q in range(nw):  # the path starts here: L = C (BIG in the words past num_d)
            for b in range(4):
                c = int(BIG)
                if w0 + q < words:
                    c = _byte(r[q], b)
                v[4 * q + b] = c
        _store(lbuf, lo, w0, words, v)
        nxt = raw()
        if n > 1:
            nxt = _load(cost, co + cstep, w0, words)
        # every lane of a warp walks the same line: each reaches each intrinsic or tile together
        for s in range(1, n):
            cur = nxt
            co = co + cstep
            lo = lo + lstep
            if s + 1 < n:  # prefetch the next pixel's costs
                nxt = _load(cost, co + cstep, w0, words)
            minp = int(0)
            up = int(BIG)  # L(k - 1) of this lane's first disparity
            dn = int(BIG)  # L(k + 1) of its last
            if wp.static(shfl):
                m = v[0]
                for j in range(g):
                    m = wp.min(m, v[j])
                minp = _warp_min(m)
                su = _shfl_from(v[g - 1], src_up)
                sd = _shfl_from(v[0], src_dn)
                if lane > 0:
                    up = su
                if lane < WARP - 1:
                    dn = sd
            else:
                t = wp.tile(v)  # shape (g, 32): t[j, l] = L(previous pixel, 4 l nw + j)
                minp = wp.tile_min(t)[0]
                if lane > 0:
                    up = wp.tile_extract(t, g - 1, lane - 1)
                if lane < WARP - 1:
                    dn = wp.tile_extract(t, 0, lane + 1)
            p2e = p2
            if adaptive != 0:
                yy = y + s * dy
                xx = x + s * dx
                p2e = wp.max(p1, p2 // wp.max(wp.abs(img[yy, xx] - img[yy - dy, xx - dx]), 1))
            base = minp + p2e
            prev = up  # the previous pixel's L(k - 1), before this step overwrites it
            for q in range(nw):
                if w0 + q < words:
                    for b in range(4):
                        j = 4 * q + b
                        old = v[j]
                        ln = dn
                        if j + 1 < g:
                            ln = v[wp.min(j + 1, g - 1)]
                        cand = wp.min(wp.min(old, prev + p1), wp.min(ln + p1, base))
                        v[j] = _byte(cur[q], b) + cand - minp
                        prev = old
            _store(lbuf, lo, w0, words, v)

    _WORDS[key] = agg
    return agg


@wp.kernel(enable_backward=False)
def _sum_paths(lbuf: wp.array4d(dtype=Any), s: wp.array3d(dtype=wp.int32)):
    y, x, k = wp.tid()
    acc = int(0)
    for p in range(lbuf.shape[0]):
        acc = acc + int(lbuf[p, y, x, k])
    s[y, x, k] = acc


KBITS = wp.constant(10)  # a disparity index below 1024 packed under a summed cost: S * 1024 + k
_LSEL: dict = {}
_VOPS: dict = {}


def _select_ops(n: int, shfl: bool):
    """The selection kernels' per-pixel block operations on a lane's ``n`` int32 values: their
    minimum over the 32 lanes (a warp reduction with ``shfl``, else a tile's), and the values
    with the winner's k - 1 .. k + 1 (and any k >= nd) set to BIG, the lane's value j being
    disparity ``k0 + j * ks``."""
    key = (n, shfl)
    if key in _VOPS:
        return _VOPS[key]
    vec = wp.types.vector(length=n, dtype=wp.int32)

    @wp.func
    def block_min(v: vec):
        r = int(0)
        if wp.static(shfl):
            m = v[0]
            for j in range(n):
                m = wp.min(m, v[j])
            r = _warp_min(m)
        else:
            r = wp.tile_min(wp.tile(v))[0]
        return r

    @wp.func
    def excluded(v: vec, k0: int, ks: int, nd: int, kb: int):
        ex = vec()
        for j in range(n):
            k = k0 + j * ks
            e = int(BIG)
            if k < nd and (k < kb - 1 or k > kb + 1):
                e = v[j]
            ex[j] = e
        return ex

    _VOPS[key] = (block_min, excluded)
    return _VOPS[key]


@wp.func
def _emit(disp: wp.array2d(dtype=wp.int16), kout: wp.array2d(dtype=wp.int32), y: int, x: int, min_d: int, nd: int,
          bp: int, second: int, sp: int, sn: int, uniq: wp.int64, subpixel: int):
    # the pixel's disparity (x 16) from its packed winner bp = S * 1024 + k, the second best and
    # the winner's neighbours' sums; invalid (min_d - 1) where not unique
    best = bp >> KBITS
    kb = bp & ((1 << KBITS) - 1)
    d16 = (min_d + kb) * SCALE
    if subpixel != 0 and kb > 0 and kb < nd - 1:
        d16 = d16 + subpixel_offset16(sp, sn, best)
    if wp.int64(best) * wp.int64(10000) > wp.int64(second) * uniq:
        d16 = (min_d - 1) * SCALE
    disp[y, x] = wp.int16(d16)
    kout[y, x] = kb


def _lane_select(ch: int, ltype, shfl: bool = False):
    """Sum, winner and right-view winner in one pass for the lanes layout, a 32-lane block per
    pixel (k = 32 j + lane as in ``_lane_aggregate``): S(k) is summed from every path's L and
    never stored; the winner and its first index come from one block minimum of S * 1024 + k,
    the second best (outside k +- 1) from another, the subpixel neighbours from a tile of S.
    With ``right`` set, each cell offers S * 1024 + k to its right-view pixel x - d by an atomic
    minimum (``rpack``, filled with NONE first), which keeps the lowest k on ties as
    ``_right_winner`` does; ``_unpack_right`` turns it into disparities. With ``shfl`` the two
    minima are warp reductions and the neighbours two shuffles (no tiles, so several pixels a
    block: any multiple of 32 as the block); without, one pixel a 32-thread block. Launch with
    ``dim = pixels * 32``."""
    key = (ch, ltype, shfl)
    if key in _LSEL:
        return _LSEL[key]
    vec = wp.types.vector(length=ch, dtype=wp.int32)
    block_min, excluded = _select_ops(ch, shfl)

    @wp.kernel(module="unique", enable_backward=False)
    def sel(lbuf: wp.array4d(dtype=ltype), disp: wp.array2d(dtype=wp.int16), kout: wp.array2d(dtype=wp.int32),
            rpack: wp.array2d(dtype=wp.int32), min_d: int, uniq: wp.int64, subpixel: int, right: int):
        i, lane = _item_lane(wp.tid())
        w = lbuf.shape[2]
        nd = lbuf.shape[3]
        y = i // w
        x = i - y * w
        sv = vec()
        pk = vec()
        for j in range(ch):
            k = j * WARP + lane
            acc = int(BIG)
            code = int(NONE)
            if k < nd:
                acc = int(0)
                for p in range(lbuf.shape[0]):
                    acc = acc + int(lbuf[p, y, x, k])
                code = (acc << KBITS) | k
                xr = x - min_d - k
                if right != 0 and xr >= 0 and xr < w:
                    wp.atomic_min(rpack, y, xr, code)
            sv[j] = acc
            pk[j] = code
        bp = block_min(pk)
        kb = bp & ((1 << KBITS) - 1)
        second = block_min(excluded(sv, lane, WARP, nd, kb))
        km = wp.max(kb - 1, 0)
        kn = wp.min(kb + 1, nd - 1)
        sp = int(0)
        sn = int(0)
        if wp.static(shfl):
            vp = int(0)
            vn = int(0)
            for j in range(ch):
                if j == km // WARP:
                    vp = sv[j]
                if j == kn // WARP:
                    vn = sv[j]
            sp = _shfl_from(vp, km % WARP)  # lane km % 32 holds k = km in register km // 32
            sn = _shfl_from(vn, kn % WARP)
        else:
            ts = wp.tile(sv)
            sp = wp.tile_extract(ts, km // WARP, km % WARP)  # every lane, the same index
            sn = wp.tile_extract(ts, kn // WARP, kn % WARP)
        if lane == 0:
            _emit(disp, kout, y, x, min_d, nd, bp, second, sp, sn, uniq, subpixel)

    _LSEL[key] = sel
    return sel


_WSEL: dict = {}


def _word_select(nw: int, ltype, shfl: bool = False):
    """``_lane_select`` for the words layout (``_word_aggregate``'s lane mapping): lane l sums
    its words' disparities 4 (l nw + q) + b over every path, a word of L a load (uint8 L: the
    even and the odd bytes of each word summed in two 16-bit halves, four sums from two adds a
    path; uint16: two words, two values each); then the same winner, second best, right-view
    atomic minima and subpixel step as ``_lane_select``, same results. ``lbuf`` is the flat
    uint32 view. Launched as ``_lane_select``."""
    key = (nw, ltype, shfl)
    if key in _WSEL:
        return _WSEL[key]
    g = 4 * nw
    vec = wp.types.vector(length=g, dtype=wp.int32)
    wide = ltype == wp.uint16
    lw = 2 if wide else 1
    block_min, excluded = _select_ops(g, shfl)

    @wp.kernel(module="unique", enable_backward=False)
    def sel(lbuf: wp.array(dtype=wp.uint32), disp: wp.array2d(dtype=wp.int16), kout: wp.array2d(dtype=wp.int32),
            rpack: wp.array2d(dtype=wp.int32), paths: int, words: int, min_d: int, uniq: wp.int64, subpixel: int,
            right: int):
        i, lane = _item_lane(wp.tid())
        h = disp.shape[0]
        w = disp.shape[1]
        nd = 4 * words
        y = i // w
        x = i - y * w
        w0 = lane * nw
        plane = h * w * words * lw  # L words a path
        base = i * words * lw  # this pixel's first L word in path 0
        sv = vec()
        pk = vec()
        for q in range(nw):
            valid = w0 + q < words
            a0 = int(BIG)
            a1 = int(BIG)
            a2 = int(BIG)
            a3 = int(BIG)
            if valid:
                if wp.static(wide):
                    a0 = int(0)
                    a1 = int(0)
                    a2 = int(0)
                    a3 = int(0)
                    for p in range(paths):
                        o = p * plane + base + 2 * (w0 + q)
                        u = _ld32(lbuf, o)
                        u2 = _ld32(lbuf, o + 1)
                        a0 = a0 + int(u & wp.uint32(0xFFFF))
                        a1 = a1 + int(u >> wp.uint32(16))
                        a2 = a2 + int(u2 & wp.uint32(0xFFFF))
                        a3 = a3 + int(u2 >> wp.uint32(16))
                else:
                    ev = wp.uint32(0)
                    od = wp.uint32(0)
                    for p in range(paths):
                        u = _ld32(lbuf, p * plane + base + w0 + q)
                        ev = ev + (u & wp.uint32(0x00FF00FF))
                        od = od + ((u >> wp.uint32(8)) & wp.uint32(0x00FF00FF))
                    a0 = int(ev & wp.uint32(0xFFFF))
                    a1 = int(od & wp.uint32(0xFFFF))
                    a2 = int(ev >> wp.uint32(16))
                    a3 = int(od >> wp.uint32(16))
            sv[4 * q] = a0
            sv[4 * q + 1] = a1
            sv[4 * q + 2] = a2
            sv[4 * q + 3] = a3
            for b in range(4):
                code = int(NONE)
                if valid:
                    k = 4 * (w0 + q) + b
                    code = (sv[4 * q + b] << KBITS) | k
                    xr = x - min_d - k
                    if right != 0 and xr >= 0 and xr < w:
                        wp.atomic_min(rpack, y, xr, code)
                pk[4 * q + b] = code
        bp = block_min(pk)
        kb = bp & ((1 << KBITS) - 1)
        second = block_min(excluded(sv, 4 * w0, 1, nd, kb))
        km = wp.max(kb - 1, 0)
        kn = wp.min(kb + 1, nd - 1)
        lm = (km >> 2) // nw  # the lane holding km, and its register
        jm = km - 4 * nw * lm
        ln = (kn >> 2) // nw
        jn = kn - 4 * nw * ln
        sp = int(0)
        sn = int(0)
        if wp.static(shfl):
            vp = int(0)
            vn = int(0)
            for j in range(g):
                if j == jm:
                    vp = sv[j]
                if j == jn:
                    vn = sv[j]
            sp = _shfl_from(vp, lm)
            sn = _shfl_from(vn, ln)
        else:
            ts = wp.tile(sv)
            sp = wp.tile_extract(ts, jm, lm)  # every lane, the same index
            sn = wp.tile_extract(ts, jn, ln)
        if lane == 0:
            _emit(disp, kout, y, x, min_d, nd, bp, second, sp, sn, uniq, subpixel)

    _WSEL[key] = sel
    return sel


@wp.kernel(enable_backward=False)
def _unpack_right(rpack: wp.array2d(dtype=wp.int32), dr: wp.array2d(dtype=wp.int32), min_d: int):
    y, xr = wp.tid()
    code = rpack[y, xr]
    kb = int(0)  # no cell reaches this right pixel: as _right_winner, index 0
    if code != NONE:
        kb = code & ((1 << KBITS) - 1)
    dr[y, xr] = min_d + kb


@wp.kernel
def _select(s: wp.array3d(dtype=wp.int32), disp: wp.array2d(dtype=wp.int16), kout: wp.array2d(dtype=wp.int32),
            min_d: int, uniq: wp.int64, subpixel: int):
    y, x = wp.tid()
    nd = s.shape[2]
    best = int(BIG)
    kb = int(0)
    for k in range(nd):
        v = s[y, x, k]
        if v < best:
            best = v
            kb = k
    second = int(BIG)
    for k in range(nd):
        if k < kb - 1 or k > kb + 1:
            second = wp.min(second, s[y, x, k])
    d16 = (min_d + kb) * SCALE
    if subpixel != 0 and kb > 0 and kb < nd - 1:
        d16 = d16 + subpixel_offset16(s[y, x, kb - 1], s[y, x, kb + 1], best)
    if wp.int64(best) * wp.int64(10000) > wp.int64(second) * uniq:
        d16 = (min_d - 1) * SCALE
    disp[y, x] = wp.int16(d16)
    kout[y, x] = kb


@wp.kernel
def _right_winner(s: wp.array3d(dtype=wp.int32), dr: wp.array2d(dtype=wp.int32), min_d: int):
    y, xr = wp.tid()
    w = s.shape[1]
    nd = s.shape[2]
    best = int(NONE)
    kb = int(0)
    for k in range(nd):
        x = xr + min_d + k
        v = int(NONE)
        if x >= 0 and x < w:
            v = s[y, x, k]
        if v < best:
            best = v
            kb = k
    dr[y, xr] = min_d + kb


@wp.kernel
def _lr_check(disp: wp.array2d(dtype=wp.int16), out: wp.array2d(dtype=wp.int16), kin: wp.array2d(dtype=wp.int32),
              dr: wp.array2d(dtype=wp.int32), min_d: int, max_diff: int):
    y, x = wp.tid()
    w = disp.shape[1]
    dl = min_d + kin[y, x]
    xr = x - dl
    v = wp.int16((min_d - 1) * SCALE)
    if xr >= 0 and xr < w:
        if wp.abs(dl - dr[y, xr]) <= max_diff:
            v = disp[y, x]
    out[y, x] = v


@wp.kernel
def _median3(src: wp.array2d(dtype=wp.int16), dst: wp.array2d(dtype=wp.int16)):
    y, x = wp.tid()
    h = src.shape[0]
    w = src.shape[1]
    # The median of 9 is the value with at most 4 smaller and at least 5 no larger.
    med = int(0)
    for i in range(9):
        vi = int(src[_clamp(y + i // 3 - 1, 0, h - 1), _clamp(x + i % 3 - 1, 0, w - 1)])
        less = int(0)
        leq = int(0)
        for j in range(9):
            vj = int(src[_clamp(y + j // 3 - 1, 0, h - 1), _clamp(x + j % 3 - 1, 0, w - 1)])
            if vj < vi:
                less = less + 1
            if vj <= vi:
                leq = leq + 1
        if less <= 4 and leq >= 5:
            med = vi
    dst[y, x] = wp.int16(med)


MAX_TILE_LANES = 1024


class SGMPlan:
    """Device buffers for one image size and disparity range; ``run`` launches every stage.

    ``aggregation``: ``"line"`` (one thread walks each path line), ``"tile"`` (one block per
    line, a lane per disparity, at most 1024 disparities), ``"lanes"`` (every path in one
    launch, a 32-lane block per line, each path's costs in its own uint8/uint16 buffer, summed
    after; at most 1024 disparities), ``"shfl"`` (the lanes layout with the step's minimum and
    neighbours by warp intrinsics instead of a tile, the selection likewise, ``shfl_block`` / 32
    lines or pixels a block; CUDA only), ``"words"`` (the lanes layout with consecutive
    disparities a lane, loaded and stored as 32-bit words, :func:`_word_aggregate` and
    :func:`_word_select`; warp intrinsics on CUDA, tiles on the CPU; num_disparities a multiple
    of 4) or ``"auto"``: words on CUDA where it fits, else shfl (words measured fastest on the
    H100, 2026-12-21: 0.976 ms a 640x480x128 frame with 8 paths against shfl's 1.604, 0.861 against
    1.062 with 4, bit-exact with numpy; libSGM 1.216 / 0.876), line on the CPU (where Warp runs
    one thread and blocks only add overhead).
    """

    def __init__(self, rt, shape, min_d: int, num_d: int, params: SGMParams, aggregation: str = "auto",
                 graph: bool | None = None, shfl_block: int = 128, cost_words: bool | None = None):
        h, w = shape
        dev = rt.device
        # CUDA: replay the frame's launches as one CUDA graph after the first run (default on
        # CUDA; the first run launches eagerly, which also loads the modules)
        self.use_graph = rt.is_cuda if graph is None else bool(graph)
        if self.use_graph and not rt.is_cuda:
            raise ValueError("graph replay needs CUDA")
        self._graph = None
        # words' kernels index the path costs by int32 words
        lbytes = len(PATHS[params.paths]) * h * w * num_d * (1 if params.path_cost_max <= 255 else 2)
        words_fit = num_d % 4 == 0 and lbytes // 4 <= 2**31 - 1
        if aggregation == "auto":
            aggregation = "line" if not rt.is_cuda or num_d > MAX_TILE_LANES else "words" if words_fit else "shfl"
        if aggregation not in ("line", "tile", "lanes", "shfl", "words"):
            raise ValueError(f"aggregation must be 'auto', 'line', 'tile', 'lanes', 'shfl' or 'words', got {aggregation!r}")
        if aggregation == "words" and num_d % 4:
            raise ValueError(f"words aggregation needs num_disparities a multiple of 4, got {num_d}")
        if aggregation == "words" and not words_fit:
            raise ValueError(f"words aggregation indexes the path costs by int32 words: {lbytes} bytes of them "
                             f"({h}x{w}, {num_d} disparities, {params.paths} paths) is over 8 GiB; use 'shfl'")
        if aggregation == "shfl" and not rt.is_cuda:
            raise ValueError("shfl aggregation needs CUDA (warp intrinsics); on the CPU use 'lanes' for the same layout")
        if aggregation != "line" and num_d > MAX_TILE_LANES:
            raise ValueError(f"{aggregation} aggregation takes at most {MAX_TILE_LANES} disparities, got {num_d}")
        self.aggregation = aggregation
        self.is_cuda = rt.is_cuda
        self.lanes = -(-num_d // 32) * 32
        self.dev, self.shape, self.min_d, self.num_d, self.params = dev, shape, min_d, num_d, params
        self.kchunk = 1 if rt.is_cuda else num_d  # disparities a cost thread computes (see _cost)
        if shfl_block <= 0 or shfl_block % WARP or shfl_block > 1024:
            raise ValueError(f"shfl_block must be a multiple of 32 up to 1024, got {shfl_block}")
        self.shfl_block = shfl_block  # threads a block for the shfl kernels: shfl_block / 32 lines or pixels
        # census costs four disparities a thread as uint32 words (_cost4): default on CUDA where
        # the count is a multiple of 4
        if cost_words is None:
            cost_words = rt.is_cuda and num_d % 4 == 0 and params.cost == "census"
        if cost_words and num_d % 4:
            raise ValueError(f"cost_words needs num_disparities a multiple of 4, got {num_d}")
        if cost_words and params.cost != "census":
            raise ValueError(f"cost_words is the census cost's kernel, not {params.cost!r}'s")
        self.cost_words = bool(cost_words)
        z = lambda shp, dt: wp.zeros(shp, dtype=dt, device=dev)  # noqa: E731
        self.left, self.right = z((h, w), wp.int32), z((h, w), wp.int32)
        self.cl, self.cr = z((h, w), wp.uint64), z((h, w), wp.uint64)
        self.cost = z((h, w, num_d), wp.uint8)
        # the same memory as (h, w, num_d / 4) uint32 words for _cost4 (self.cost owns it)
        self.cost4 = (wp.array(ptr=self.cost.ptr, dtype=wp.uint32, shape=(h, w, num_d // 4), device=dev, copy=False)
                      if self.cost_words else None)
        # summed costs: the lanes layout never stores them (fetch_stage("summed") sums on demand)
        self.s = z((h, w, num_d), wp.int32) if aggregation not in ("lanes", "shfl", "words") else None
        self.k, self.dr = z((h, w), wp.int32), z((h, w), wp.int32)
        self.sel, self.chk, self.out = z((h, w), wp.int16), z((h, w), wp.int16), z((h, w), wp.int16)
        self.lines = []
        self.lanes_layout = aggregation in ("lanes", "shfl", "words")
        if self.lanes_layout:  # every path's lines in one launch, each path's L in lbuf[path]
            self.lane_lines = [wp.array(c, dtype=wp.int32, device=dev) for c in all_path_lines(h, w, PATHS[params.paths])]
            self.ltype = wp.uint8 if params.path_cost_max <= 255 else wp.uint16
            self.lbuf = z((len(PATHS[params.paths]), h, w, num_d), self.ltype)
            self.chunks = -(-num_d // WARP)
            if aggregation == "words":  # flat uint32 views of the cost volume and of lbuf (they own the memory)
                self.nw = -(-(num_d // 4) // WARP)  # cost words a lane
                flat = lambda a, nbytes: wp.array(ptr=a.ptr, dtype=wp.uint32, shape=(nbytes // 4,), device=dev,  # noqa: E731
                                                  copy=False)
                self.cost_flat = flat(self.cost, h * w * num_d)
                self.lbuf_flat = flat(self.lbuf, self.lbuf.size * (2 if self.ltype == wp.uint16 else 1))
            self.rpack = z((h, w), wp.int32)  # the right-view winner, packed S * 1024 + k
        for dy, dx in PATHS[params.paths] if not self.lanes_layout else ():
            ys, xs = path_starts(h, w, dy, dx)
            buf = z((ys.shape[0], num_d), wp.int32) if aggregation == "line" else None  # the line kernel's scratch
            self.lines.append((dy, dx, wp.array(ys, dtype=wp.int32, device=dev), wp.array(xs, dtype=wp.int32, device=dev),
                               buf))

    def upload(self, left: np.ndarray, right: np.ndarray) -> None:
        wp.copy(self.left, wp.array(left.astype(np.int32), dtype=wp.int32, device=self.dev))
        wp.copy(self.right, wp.array(right.astype(np.int32), dtype=wp.int32, device=self.dev))

    def run(self) -> None:
        if self._graph is not None:
            wp.capture_launch(self._graph)
            return
        self._launch()
        if self.use_graph:
            with wp.ScopedCapture(device=self.dev, force_module_load=False) as cap:
                self._launch()
            self._graph = cap.graph

    def _launch(self) -> None:
        p, dev = self.params, self.dev
        h, w = self.shape
        rx, ry = p.census_width // 2, p.census_height // 2
        if p.cost == "census":
            wp.launch(_census, dim=(h, w), inputs=[self.left, self.cl, rx, ry], device=dev)
            wp.launch(_census, dim=(h, w), inputs=[self.right, self.cr, rx, ry], device=dev)
            if self.cost_words:
                wp.launch(_cost4, dim=(h, w, self.num_d // 4),
                          inputs=[self.cl, self.cr, self.cost4, self.min_d, p.census_bits], device=dev)
            else:
                wp.launch(_cost, dim=(h, w, self.num_d // self.kchunk),
                          inputs=[self.cl, self.cr, self.cost, self.min_d, p.census_bits, self.kchunk], device=dev)
        else:
            wp.launch(_intensity_cost, dim=(h, w, self.num_d // self.kchunk),
                      inputs=[self.left, self.right, self.cost, self.min_d, int(p.cost == "bt"), self.kchunk], device=dev)
        uniq, lr = wp.int64(p.uniqueness_x10000), p.lr_check
        if self.lanes_layout:
            n = self.lane_lines[0].shape[0]
            shfl = self.aggregation == "shfl" or (self.aggregation == "words" and self.is_cuda)
            block = self.shfl_block if shfl else WARP  # the tile kernels are one warp a block
            if self.aggregation == "words":
                wp.launch(_word_aggregate(self.nw, self.ltype, shfl), dim=n * WARP, block_dim=block, device=dev,
                          inputs=[self.cost_flat, self.left, self.lbuf_flat, *self.lane_lines, self.num_d // 4, p.p1,
                                  p.p2, int(p.adaptive_p2)])
            else:
                wp.launch(_lane_aggregate(self.chunks, self.ltype, shfl), dim=n * WARP, block_dim=block, device=dev,
                          inputs=[self.cost, self.left, self.lbuf, *self.lane_lines, p.p1, p.p2, int(p.adaptive_p2)])
            if lr:
                self.rpack.fill_(NONE)
            if self.aggregation == "words":
                sel = _word_select(self.nw, self.ltype, shfl)
                sel_args = [self.lbuf_flat, self.sel, self.k, self.rpack, self.lbuf.shape[0], self.num_d // 4,
                            self.min_d, uniq, int(p.subpixel), int(lr)]
            else:
                sel = _lane_select(self.chunks, self.ltype, shfl)
                sel_args = [self.lbuf, self.sel, self.k, self.rpack, self.min_d, uniq, int(p.subpixel), int(lr)]
            wp.launch(sel, dim=h * w * WARP, block_dim=block, device=dev, inputs=sel_args)
            if lr:
                wp.launch(_unpack_right, dim=(h, w), inputs=[self.rpack, self.dr, self.min_d], device=dev)
        for n, (dy, dx, ys, xs, buf) in enumerate(self.lines):  # the first path writes S, the others add
            if self.aggregation == "tile":
                wp.launch_tiled(_tiled_aggregate(self.lanes), dim=[ys.shape[0]], block_dim=self.lanes, device=dev,
                                inputs=[self.cost, self.left, self.s, ys, xs, dy, dx, p.p1, p.p2, int(p.adaptive_p2),
                                        int(n > 0)])
            else:
                wp.launch(_aggregate, dim=ys.shape[0], device=dev,
                          inputs=[self.cost, self.left, self.s, buf, ys, xs, dy, dx, p.p1, p.p2, int(p.adaptive_p2),
                                  int(n > 0)])
        if not self.lanes_layout:
            wp.launch(_select, dim=(h, w), inputs=[self.s, self.sel, self.k, self.min_d, uniq, int(p.subpixel)], device=dev)
            if lr:
                wp.launch(_right_winner, dim=(h, w), inputs=[self.s, self.dr, self.min_d], device=dev)
        last = self.sel
        if lr:
            wp.launch(_lr_check, dim=(h, w), inputs=[self.sel, self.chk, self.k, self.dr, self.min_d, p.lr_max_diff], device=dev)
            last = self.chk
        if p.median:
            wp.launch(_median3, dim=(h, w), inputs=[last, self.out], device=dev)
            last = self.out
        self._last = last

    def device_disparity(self):
        """The last run's int16 disparity where it was computed (not a copy)."""
        return self._last

    def fetch(self) -> np.ndarray:
        return self._last.numpy()

    def fetch_stage(self, name: str) -> np.ndarray:
        if name == "summed" and self.lanes_layout:  # S is never stored: sum the paths' L now
            h, w = self.shape
            if self.s is None:
                self.s = wp.zeros((h, w, self.num_d), dtype=wp.int32, device=self.dev)
            wp.launch(_sum_paths, dim=(h, w, self.num_d), inputs=[self.lbuf, self.s], device=self.dev)
        table = {"census_left": self.cl, "census_right": self.cr, "cost": self.cost, "summed": self.s,
                 "selected": self.sel, "right": self.dr, "checked": self.chk if self.params.lr_check else self.sel,
                 "disparity16": self._last}
        return table[name].numpy()
