"""Taichi scan insertion into a box of voxels; the same kernels as ``_warp`` (see there):
``_mark`` (a thread per point: OctoMap's set-up, float32 operations done in double and
rounded, the DDA, free stamps), ``_mark_occ`` (the end voxels' occupied stamps) and ``_apply``
(one clamped log-odds update per stamped voxel, the stamp cleared)."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels.raycast import (
    APPLY_THREADS, COUNT_SLOTS as SLOTS, INDEX_PAGE as PAGE_EDGE, INDEX_SHIFT as SHIFT, INDEX_STATE, KEY_BLOCKS,
    TopBox, bound_chunks, reduce_bounds, sum_slots,
)

ti = import_taichi()

UNKNOWN = -1.0e30
BLOCK = 256  # voxels (consecutive linear indices) a block flag covers
PAGE_CELLS = PAGE_EDGE**3  # entries of a page of the block index


@ti.func
def _r32_bits(x):
    # x rounded to the nearest float32 (ties to even), as a float64, by integer operations on the
    # bits for normal float32 magnitudes (the cast below 2^-126, float32's subnormals, and past
    # its range): LLVM narrows a cast pair's fptrunc(op(fpext a, fpext b)) to the float op (exact
    # as such), and on CUDA that float op can then take part in code the float64 arithmetic would
    # not have; the H100 put one ray's DDA through a different corner that way (2026-12-22,
    # Taichi only; see NOTES-ogrid.md). No pass narrows integer operations.
    r = ti.cast(ti.cast(x, ti.f32), ti.f64)
    a = ti.abs(x)
    if a >= ti.f64(2.0**-126) and a < ti.f64(2.0**127):
        b = ti.bit_cast(x, ti.i64)
        b = (b + ti.i64(0x0FFFFFFF) + ((b >> ti.i64(29)) & ti.i64(1))) & ti.i64(-0x20000000)
        r = ti.bit_cast(b, ti.f64)
    return r


@ti.func
def _r32(x):
    # the ray set-up's float32 rounding: _r32_bits, except on x86-64 CPUs, where the cast pair
    # stays (narrowed float ops are exact there too: Taichi targets x86-64's baseline, which has
    # no FMA to contract into), since the bit path cost 10-15 % of the synthetic frame's insertion
    # on the VM (59 -> 65-69 ms); AArch64 has FMA, so arm64 takes the bits
    r = ti.cast(ti.cast(x, ti.f32), ti.f64)
    if ti.static(_round_by_bits()):
        r = _r32_bits(x)
    return r


def _round_by_bits() -> bool:
    """Whether _r32 rounds by integer operations (decided at compile time: on every arch but x86-64)."""
    return ti.lang.impl.current_cfg().arch != ti.x64


@ti.func
def _finite32(x):
    # on the bits, so that fast_math cannot fold it away
    return (ti.bit_cast(x, ti.i32) & 0x7F800000) != 0x7F800000


@ti.func
def _norm32(x, y, z):
    return ti.sqrt(_r32(_r32(_r32(x * x) + _r32(y * y)) + _r32(z * z)))


@ti.func
def _key(x, inv_res):
    return ti.floor(inv_res * x) + 32768.0


@ti.func
def _inside(k):
    return k >= 0.0 and k < 65536.0


@ti.func
def _box_index(c0, c1, c2, lo0, lo1, lo2, n0, n1, n2):
    # the row-major index of key (c0, c1, c2) in the box, -1 outside it
    i0, i1, i2 = c0 - lo0, c1 - lo1, c2 - lo2
    j = -1
    if 0 <= i0 < n0 and 0 <= i1 < n1 and 0 <= i2 < n2:
        j = (i0 * n1 + i1) * n2 + i2
    return j


@ti.func
def _free(stamp: ti.template(), flags: ti.template(), j):
    # most voxels near the origin are crossed by many rays: read before the write; every writer
    # of a voxel writes the same 1, so the race is harmless
    if stamp[j] == 0:
        stamp[j] = ti.u8(1)
        flags[j // BLOCK] = ti.u8(1)


@ti.func
def _touch(stamp: ti.template(), flags: ti.template(), c0, c1, c2, lo0, lo1, lo2, n0, n1, n2):
    j = _box_index(c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
    if j >= 0:
        _free(stamp, flags, j)
    return j >= 0


@ti.func
def _margin(a, b, lo, n):
    # both ends of a ray at least one voxel inside the box along this axis
    return ti.min(a, b) > lo and ti.max(a, b) < lo + n - 1


@ti.func
def _pick_axis(t0, t1, t2):
    # the axis of the smallest tMax, ties as computeRayKeys breaks them (z over y over x)
    dim = 2
    if t0 < t1:
        if t0 < t2:
            dim = 0
    elif t1 < t2:
        dim = 1
    return dim


@ti.func
def _walk_box(stamp: ti.template(), flags: ti.template(), j0_, je, j0, j1, j2, t0_, t1_, t2_, d0, d1, d2, length):
    # See _warp._walk_box: a running linear index, no bounds checks per axis.
    j, t0, t1, t2 = j0_, t0_, t1_, t2_
    cells = stamp.shape[0]
    left = False
    _free(stamp, flags, j)
    while True:
        dim = _pick_axis(t0, t1, t2)
        if dim == 0:
            j += j0
            t0 += d0
        elif dim == 1:
            j += j1
            t1 += d1
        else:
            j += j2
            t2 += d2
        if j == je or ti.min(ti.min(t0, t1), t2) > length:
            break
        if j < 0 or j >= cells:
            left = True
            break
        _free(stamp, flags, j)
    return left


@ti.func
def _axis(u, num_plus, num_minus, res):
    # (step, tMax, tDelta) of one axis, as computeRayKeys sets them up
    s, t, d = 0, ti.f64(1.0e300), ti.f64(0.0)
    if u > 0.0:
        s, t, d = 1, num_plus / u, res / u
    elif u < 0.0:
        s, t, d = -1, num_minus / u, res / (-u)
    return ti.Vector([ti.cast(s, ti.f64), t, d], dt=ti.f64)


@ti.kernel
def _mark(pts: ti.types.ndarray(dtype=ti.f32, ndim=2), o0: ti.f64, o1: ti.f64, o2: ti.f64, ko0: ti.i32, ko1: ti.i32,
          ko2: ti.i32, np0: ti.f64, np1: ti.f64, np2: ti.f64, nm0: ti.f64, nm1: ti.f64, nm2: ti.f64, res: ti.f64,
          inv_res: ti.f64, max_range: ti.f64, mr32: ti.f64, lo0: ti.i32, lo1: ti.i32, lo2: ti.i32, n0: ti.i32,
          n1: ti.i32, n2: ti.i32, stamp: ti.types.ndarray(dtype=ti.u8, ndim=1),
          flags: ti.types.ndarray(dtype=ti.u8, ndim=1), occ: ti.types.ndarray(dtype=ti.i32, ndim=1),
          counts: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    for k in range(counts.shape[0]):  # the scan's counters zeroed first (one launch instead of a fill and this)
        counts[k] = 0
    for i in range(pts.shape[0]):
        slot = i % 64
        occ[i] = -1
        if not (_finite32(pts[i, 0]) and _finite32(pts[i, 1]) and _finite32(pts[i, 2])):
            ti.atomic_add(counts[384 + slot], 1)  # device points are not checked on the host
            continue
        px, py, pz = ti.cast(pts[i, 0], ti.f64), ti.cast(pts[i, 1], ti.f64), ti.cast(pts[i, 2], ti.f64)
        dx, dy, dz = _r32(px - o0), _r32(py - o1), _r32(pz - o2)
        dist = _norm32(dx, dy, dz)
        near = max_range < 0.0 or dist <= max_range
        ex, ey, ez = px, py, pz
        if not near:
            ti.atomic_add(counts[64 + slot], 1)
            ln = _r32(dist)
            ex = _r32(o0 + _r32(_r32(dx / ln) * mr32))
            ey = _r32(o1 + _r32(_r32(dy / ln) * mr32))
            ez = _r32(o2 + _r32(_r32(dz / ln) * mr32))
        kp0, kp1, kp2 = _key(px, inv_res), _key(py, inv_res), _key(pz, inv_res)
        if not (_inside(kp0) and _inside(kp1) and _inside(kp2)):
            ti.atomic_add(counts[slot], 1)
        elif near:
            occ[i] = _box_index(ti.cast(kp0, ti.i32), ti.cast(kp1, ti.i32), ti.cast(kp2, ti.i32), lo0, lo1, lo2,
                                n0, n1, n2)
            if occ[i] < 0:
                ti.atomic_add(counts[128 + slot], 1)
        ke0, ke1, ke2 = _key(ex, inv_res), _key(ey, inv_res), _key(ez, inv_res)
        if _inside(ke0) and _inside(ke1) and _inside(ke2):
            e0, e1, e2 = ti.cast(ke0, ti.i32), ti.cast(ke1, ti.i32), ti.cast(ke2, ti.i32)
            if not (e0 == ko0 and e1 == ko1 and e2 == ko2):
                ddx, ddy, ddz = _r32(ex - o0), _r32(ey - o1), _r32(ez - o2)
                length = _r32(_norm32(ddx, ddy, ddz))
                a0 = _axis(_r32(ddx / length), np0, nm0, res)
                a1 = _axis(_r32(ddy / length), np1, nm1, res)
                a2 = _axis(_r32(ddz / length), np2, nm2, res)
                s0, s1, s2 = ti.cast(a0[0], ti.i32), ti.cast(a1[0], ti.i32), ti.cast(a2[0], ti.i32)
                t0, t1, t2 = a0[1], a1[1], a2[1]
                c0, c1, c2 = ko0, ko1, ko2
                clipped = False
                done = False
                if _margin(ko0, e0, lo0, n0) and _margin(ko1, e1, lo1, n1) and _margin(ko2, e2, lo2, n2):
                    j = ((ko0 - lo0) * n1 + (ko1 - lo1)) * n2 + (ko2 - lo2)
                    je = ((e0 - lo0) * n1 + (e1 - lo1)) * n2 + (e2 - lo2)
                    clipped = _walk_box(stamp, flags, j, je, s0 * n1 * n2, s1 * n2, s2, t0, t1, t2, a0[2], a1[2],
                                        a2[2], length)
                    done = True
                else:
                    clipped = not _touch(stamp, flags, c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
                while not done:
                    dim = _pick_axis(t0, t1, t2)
                    if dim == 0:
                        c0 += s0
                        t0 += a0[2]
                    elif dim == 1:
                        c1 += s1
                        t1 += a1[2]
                    else:
                        c2 += s2
                        t2 += a2[2]
                    if c0 == e0 and c1 == e1 and c2 == e2:
                        done = True
                    elif ti.min(ti.min(t0, t1), t2) > length:
                        done = True
                    elif not _touch(stamp, flags, c0, c1, c2, lo0, lo1, lo2, n0, n1, n2):
                        clipped = True
                if clipped:
                    ti.atomic_add(counts[192 + slot], 1)


@ti.kernel
def _mark_occ(occ: ti.types.ndarray(dtype=ti.i32, ndim=1), n: ti.i32, stamp: ti.types.ndarray(dtype=ti.u8, ndim=1),
              flags: ti.types.ndarray(dtype=ti.u8, ndim=1)):
    # after _mark, the occupied stamps of its n points' end voxels: occupied (2) beats free
    # whatever order the threads ran in
    for i in range(n):
        j = occ[i]
        if j >= 0:
            stamp[j] = ti.u8(2)
            flags[j // BLOCK] = ti.u8(1)


@ti.func
def _update(stamp: ti.template(), values: ti.template(), j, vi, hit, miss, cmin, cmax):
    # stamped voxel j's clamped update of log-odds values[vi]; its stamp cleared for the next
    # scan. 1 if occupied
    st = stamp[j]
    d = miss
    if st == 2:
        d = hit
    v = values[vi]
    if v < ti.f32(-1.0e29):
        v = 0.0
    values[vi] = ti.min(ti.max(v + d, cmin), cmax)
    stamp[j] = ti.u8(0)
    return ti.select(st == 2, 1, 0)


@ti.func
def _update_run(stamp: ti.template(), values: ti.template(), j0, v0, n, hit, miss, cmin, cmax):
    # _update on the stamped voxels of n consecutive window indices from j0, log-odds from v0;
    # (free, occupied) updated
    n_free, n_occ = 0, 0
    for k in range(n):
        if stamp[j0 + k] != 0:
            o = _update(stamp, values, j0 + k, v0 + k, hit, miss, cmin, cmax)
            n_occ += o
            n_free += 1 - o
    return ti.Vector([n_free, n_occ], dt=ti.i32)


@ti.func
def _add_counts(counts: ti.template(), slot, nv):
    ti.atomic_add(counts[256 + slot % 64], nv[0])
    ti.atomic_add(counts[320 + slot % 64], nv[1])


@ti.kernel
def _apply_blocks(stamp: ti.types.ndarray(dtype=ti.u8, ndim=1), flags: ti.types.ndarray(dtype=ti.u8, ndim=1),
                  values: ti.types.ndarray(dtype=ti.f32, ndim=1), hit: ti.f32, miss: ti.f32, cmin: ti.f32,
                  cmax: ti.f32, counts: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    # CPU: a thread a block, only the flagged blocks swept (a scan touches ~3 % of a 5 cm box)
    for b in range(flags.shape[0]):
        if flags[b] != 0:
            flags[b] = ti.u8(0)
            j0 = b * BLOCK
            _add_counts(counts, b, _update_run(stamp, values, j0, j0, ti.min(BLOCK, stamp.shape[0] - j0), hit, miss,
                                               cmin, cmax))


@ti.kernel
def _apply_voxels(stamp: ti.types.ndarray(dtype=ti.u8, ndim=1), flags: ti.types.ndarray(dtype=ti.u8, ndim=1),
                  values: ti.types.ndarray(dtype=ti.f32, ndim=1), hit: ti.f32, miss: ti.f32, cmin: ti.f32,
                  cmax: ti.f32, counts: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    # GPU: a thread a voxel, then the flags cleared (a second loop of the same launch)
    for j in range(stamp.shape[0]):
        if flags[j // BLOCK] != 0 and stamp[j] != 0:
            o = _update(stamp, values, j, j, hit, miss, cmin, cmax)
            ti.atomic_add(counts[256 + 64 * o + j % 64], 1)
    for b in range(flags.shape[0]):
        flags[b] = ti.u8(0)


@ti.func
def _block_base(b, n1, n2, nb1, nb2):
    # window index of voxel 0 of the window's 8^3 block b
    b0, b1, b2 = b // (nb1 * nb2), (b // nb2) % nb1, b % nb2
    return ((b0 * 8) * n1 + b1 * 8) * n2 + b2 * 8


@ti.func
def _row(r, n1, n2):
    # offset of row r (0..63, x-major) of a block from its voxel 0
    return (r // 8) * n1 * n2 + (r % 8) * n2


@ti.func
def _block_voxel(b, v, n1, n2, nb1, nb2):
    # window index of voxel v (x-major, 0..511) of the window's 8^3 block b
    return _block_base(b, n1, n2, nb1, nb2) + _row(v // 8, n1, n2) + v % 8


@ti.func
def _page(k0, k1, k2, t0, t1, t2, tn1, tn2):
    # the top box's entry of block key (k0, k1, k2) (as Warp's)
    return ((((k0 + SHIFT) // PAGE_EDGE) - t0) * tn1 + ((k1 + SHIFT) // PAGE_EDGE) - t1) * tn2 + (
        (k2 + SHIFT) // PAGE_EDGE) - t2


@ti.func
def _page_entry(k0, k1, k2):
    # the block's entry in its page of the index
    return (((k0 + SHIFT) % PAGE_EDGE) * PAGE_EDGE + (k1 + SHIFT) % PAGE_EDGE) * PAGE_EDGE + (k2 + SHIFT) % PAGE_EDGE


@ti.func
def _window_key(b, bl0, bl1, bl2, nb1, nb2):
    # the block key of the window's block b (as Warp's)
    return bl0 + b // (nb1 * nb2), bl1 + (b // nb2) % nb1, bl2 + b % nb2


@ti.kernel
def _touched_blocks(stamp: ti.types.ndarray(dtype=ti.u8, ndim=1), flags: ti.types.ndarray(dtype=ti.u8, ndim=1),
                    n1: ti.i32, n2: ti.i32, nb1: ti.i32, nb2: ti.i32, bl0: ti.i32, bl1: ti.i32, bl2: ti.i32,
                    top: ti.types.ndarray(dtype=ti.i32, ndim=1), t0: ti.i32, t1: ti.i32, t2: ti.i32, tn1: ti.i32,
                    tn2: ti.i32, touched: ti.types.ndarray(dtype=ti.u8, ndim=1),
                    counts: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    # as Warp's: a thread a slab of a window block, its free / occupied updates counted, its
    # block flagged touched (the flags zeroed first, in this launch) and the missing index page it
    # needs marked wanted (-2); a touched block outside OctoMap's keys or the top box counted as a
    # ray that left
    for b in range(touched.shape[0]):
        touched[b] = ti.u8(0)
    for b, a in ti.ndrange(touched.shape[0], 8):
        nv = ti.Vector([0, 0], dt=ti.i32)
        base = _block_base(b, n1, n2, nb1, nb2) + a * n1 * n2
        for r in range(8):
            j = base + r * n2
            if flags[j // BLOCK] != 0 or flags[(j + 7) // BLOCK] != 0:
                for k in range(8):
                    st = stamp[j + k]
                    if st == 2:
                        nv[1] += 1
                    elif st != 0:
                        nv[0] += 1
        if nv[0] + nv[1] > 0:
            _add_counts(counts, b * 8 + a, nv)
            touched[b] = ti.u8(1)
            k0, k1, k2 = _window_key(b, bl0, bl1, bl2, nb1, nb2)
            p = _page(k0, k1, k2, t0, t1, t2, tn1, tn2)
            if ti.min(ti.min(k0, k1), k2) >= 0 and ti.max(ti.max(k0, k1), k2) < KEY_BLOCKS and 0 <= p < top.shape[0]:
                if top[p] == -1:
                    top[p] = -2
            else:
                ti.atomic_add(counts[3 * SLOTS + b % SLOTS], 1)


@ti.kernel
def _alloc_pages(top: ti.types.ndarray(dtype=ti.i32, ndim=1), counts: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 state: ti.types.ndarray(dtype=ti.i32, ndim=1), p0: ti.i32, p1: ti.i32, p2: ti.i32, pn0: ti.i32,
                 pn1: ti.i32, pn2: ti.i32, tn1: ti.i32, tn2: ti.i32, page_cap: ti.i32):
    # as Warp's: a page numbered for each wanted top entry of the window's pages while there is
    # room (refused and counted in state[4] otherwise); the window check into state[5] (where
    # it failed, the marks undone); the scan's pair count cleared
    bad = 0
    ti.loop_config(serialize=True)
    for s in range(2 * SLOTS, 4 * SLOTS):
        bad += counts[s]
    state[2] = 0
    state[5] = bad
    for t in range(pn0 * pn1 * pn2):
        p = ((p0 + t // (pn1 * pn2)) * tn1 + p1 + (t // pn2) % pn1) * tn2 + p2 + t % pn2
        if top[p] == -2:
            if bad != 0:
                top[p] = -1
            else:
                q = ti.atomic_add(state[1], 1)
                if q < page_cap:
                    top[p] = q
                else:
                    ti.atomic_add(state[4], 1)


@ti.kernel
def _alloc_blocks(touched: ti.types.ndarray(dtype=ti.u8, ndim=1), top: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  t0: ti.i32, t1: ti.i32, t2: ti.i32, tn1: ti.i32, tn2: ti.i32,
                  pages: ti.types.ndarray(dtype=ti.i32, ndim=1), keys: ti.types.ndarray(dtype=ti.i32, ndim=2),
                  state: ti.types.ndarray(dtype=ti.i32, ndim=1), bl0: ti.i32, bl1: ti.i32, bl2: ti.i32, nb1: ti.i32,
                  nb2: ti.i32, cap: ti.i32, ids: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  slots: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    # as Warp's: a touched block's pool slot from the index, new blocks numbered while the pool
    # has room (refused and counted in state[3], left touched), keys kept, pairs appended
    ok = state[5] == 0
    for b in range(touched.shape[0]):
        if ok and touched[b] != 0:
            k0, k1, k2 = _window_key(b, bl0, bl1, bl2, nb1, nb2)
            q = top[_page(k0, k1, k2, t0, t1, t2, tn1, tn2)]
            if q >= 0:
                e = q * PAGE_CELLS + _page_entry(k0, k1, k2)
                s = pages[e]
                if s < 0:
                    s = ti.atomic_add(state[0], 1)
                    if s >= cap:
                        ti.atomic_add(state[3], 1)
                        s = -1
                    else:
                        pages[e] = s
                        keys[s, 0], keys[s, 1], keys[s, 2] = k0, k1, k2
                if s >= 0:
                    t = ti.atomic_add(state[2], 1)
                    ids[t] = b
                    slots[t] = s
                    touched[b] = ti.u8(0)


@ti.kernel
def _apply_pool_blocks(stamp: ti.types.ndarray(dtype=ti.u8, ndim=1), ids: ti.types.ndarray(dtype=ti.i32, ndim=1),
                       slots: ti.types.ndarray(dtype=ti.i32, ndim=1), m: ti.i32, n1: ti.i32, n2: ti.i32, nb1: ti.i32,
                       nb2: ti.i32,
                       values: ti.types.ndarray(dtype=ti.f32, ndim=1), hit: ti.f32, miss: ti.f32, cmin: ti.f32,
                       cmax: ti.f32):
    # CPU: _apply_pool a thread a block, its rows of 8 found once (the counts: _touched_blocks')
    for t in range(m):
        base = ti.cast(slots[t], ti.i64) * 512
        b0 = _block_base(ids[t], n1, n2, nb1, nb2)
        for r in range(64):
            _update_run(stamp, values, b0 + _row(r, n1, n2), base + r * 8, 8, hit, miss, cmin, cmax)


@ti.kernel
def _copy_top(old: ti.types.ndarray(dtype=ti.i32, ndim=1), grown: ti.types.ndarray(dtype=ti.i32, ndim=1), n: ti.i32,
              o0: ti.i32, o1: ti.i32, o2: ti.i32, on1: ti.i32, on2: ti.i32, nn1: ti.i32, nn2: ti.i32):
    # as Warp's: the old top box's n entries into the grown one
    for t in range(n):
        grown[((o0 + t // (on1 * on2)) * nn1 + o1 + (t // on2) % on1) * nn2 + o2 + t % on2] = old[t]


@ti.kernel
def _apply_pairs(stamp: ti.types.ndarray(dtype=ti.u8, ndim=1), ids: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 slots: ti.types.ndarray(dtype=ti.i32, ndim=1), state: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 n1: ti.i32, n2: ti.i32, nb1: ti.i32, nb2: ti.i32, values: ti.types.ndarray(dtype=ti.f32, ndim=1),
                 hit: ti.f32, miss: ti.f32, cmin: ti.f32, cmax: ti.f32, stride: ti.i32):
    # GPU: the update of the pairs _alloc_blocks appended (state[2], never read by the host), a
    # thread a voxel: ``stride`` threads stepping through the voxels ``stride`` apart
    for i0 in range(stride):
        m = state[2] * 512
        i = i0
        while i < m:
            t, v = i // 512, i % 512
            j = _block_voxel(ids[t], v, n1, n2, nb1, nb2)
            if stamp[j] != 0:
                _update(stamp, values, j, ti.cast(slots[t], ti.i64) * 512 + v, hit, miss, cmin, cmax)
            i += stride


@ti.kernel
def _bounds(pts: ti.types.ndarray(dtype=ti.f32, ndim=2), b: ti.types.ndarray(dtype=ti.f32, ndim=2),
            finite: ti.types.ndarray(dtype=ti.i32, ndim=1), chunk: ti.i32):
    # per chunk c of ``chunk`` consecutive points: min (b[c, 0:3]) and max (b[c, 3:6]) of its
    # finite points and how many are finite (no atomics: a thread a chunk; the host reduces)
    n = pts.shape[0]
    for c in range(b.shape[0]):
        lo = ti.Vector([ti.math.inf, ti.math.inf, ti.math.inf], ti.f32)
        hi = -lo
        k = 0
        for i in range(c * chunk, ti.min(c * chunk + chunk, n)):
            if _finite32(pts[i, 0]) and _finite32(pts[i, 1]) and _finite32(pts[i, 2]):
                k += 1
                for a in ti.static(range(3)):
                    lo[a] = ti.min(lo[a], pts[i, a])
                    hi[a] = ti.max(hi[a], pts[i, a])
        for a in ti.static(range(3)):
            b[c, a] = lo[a]
            b[c, 3 + a] = hi[a]
        finite[c] = k


def points_bounds(pts):
    """(min (3,), max (3,), finite count) of device points' finite rows, float32 on the host."""
    chunks, chunk = bound_chunks(int(pts.shape[0]))
    # numpy outputs: written in place on the CPU, copied to a GPU and back within the one launch
    # (two ndarrays created and read back cost ~0.5 ms a call on an H100's host)
    b, finite = np.empty((chunks, 6), np.float32), np.empty(chunks, np.int32)
    _bounds(pts, b, finite, chunk)
    return reduce_bounds(b, finite)


def upload_points(dev, pts: np.ndarray):
    """A float32 (N, 3) Taichi ndarray holding ``pts`` (on the arch Taichi runs on)."""
    p = np.ascontiguousarray(pts, np.float32).reshape(-1, 3)
    t = ti.ndarray(ti.f32, shape=p.shape)
    if p.size:
        t.from_numpy(p)
    return t


def own_points(dev, pts):
    """``pts`` if it is a Taichi ndarray (None if it is not); it must be float32 (N, 3)."""
    from taichi.lang._ndarray import Ndarray

    if not isinstance(pts, Ndarray):
        return None
    if pts.dtype != ti.f32 or len(pts.shape) != 2 or pts.shape[1] != 3:
        raise TypeError(f"device points must be a float32 (N, 3) Taichi ndarray, got {pts.dtype} {tuple(pts.shape)}")
    return pts


@ti.kernel
def _copy_f32(src: ti.types.ndarray(dtype=ti.f32, ndim=1), dst: ti.types.ndarray(dtype=ti.f32, ndim=1)):
    for i in range(src.shape[0]):
        dst[i] = src[i]


@ti.kernel
def _join_i32(a: ti.types.ndarray(dtype=ti.i32, ndim=1), b: ti.types.ndarray(dtype=ti.i32, ndim=1),
              out: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    # out = a then b: two device arrays read back in one copy (one wait on a GPU)
    for i in range(a.shape[0] + b.shape[0]):
        if i < a.shape[0]:
            out[i] = a[i]
        else:
            out[i] = b[i - a.shape[0]]


@ti.func
def _box_value(values: ti.template(), c0, c1, c2, lo0, lo1, lo2, n0, n1, n2):
    # a voxel's log-odds, UNKNOWN outside the box
    j = _box_index(c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
    v = ti.f32(UNKNOWN)
    if j >= 0:
        v = values[j]
    return v


@ti.func
def _centre32(k, res):
    return ti.cast((ti.cast(k - 32768, ti.f64) + 0.5) * res, ti.f32)


@ti.func
def _cast_axis(u, k, o, res):
    # (step, tMax, tDelta) of one axis, as the numpy cast_ray sets them up
    s, t, d = 0, ti.f64(1.7976931348623157e308), ti.f64(1.7976931348623157e308)
    if u > 0.0:
        s, t, d = 1, ((ti.cast(k - 32768, ti.f64) + 0.5) * res + res * 0.5 - o) / u, res / u
    elif u < 0.0:
        s, t, d = -1, ((ti.cast(k - 32768, ti.f64) + 0.5) * res + (-res) * 0.5 - o) / u, res / (-u)
    return ti.Vector([ti.cast(s, ti.f64), t, d], dt=ti.f64)


@ti.kernel
def _cast(org: ti.types.ndarray(dtype=ti.f32, ndim=2), dirs: ti.types.ndarray(dtype=ti.f32, ndim=2),
          values: ti.types.ndarray(dtype=ti.f32, ndim=1), lo0: ti.i32, lo1: ti.i32, lo2: ti.i32, n0: ti.i32,
          n1: ti.i32, n2: ti.i32, res: ti.f64, inv_res: ti.f64, thr: ti.f32, max_range: ti.f64, ignore_unknown: ti.i32,
          hit: ti.types.ndarray(dtype=ti.i32, ndim=1), ends: ti.types.ndarray(dtype=ti.f32, ndim=2)):
    # One ray a thread, the numpy cast_ray's arithmetic step for step (see _warp._cast).
    for i in range(org.shape[0]):
        o0, o1, o2 = ti.cast(org[i, 0], ti.f64), ti.cast(org[i, 1], ti.f64), ti.cast(org[i, 2], ti.f64)
        c0 = ti.cast(_key(o0, inv_res), ti.i32)
        c1 = ti.cast(_key(o1, inv_res), ti.i32)
        c2 = ti.cast(_key(o2, inv_res), ti.i32)
        ends[i, 0], ends[i, 1], ends[i, 2] = _centre32(c0, res), _centre32(c1, res), _centre32(c2, res)
        hit[i] = 0
        v = _box_value(values, c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
        known = v > ti.f32(-1.0e29)
        walk = True
        if known and v > thr:
            hit[i] = 1
            walk = False
        elif not known and ignore_unknown == 0:
            walk = False
        if walk:
            d0, d1, d2 = ti.cast(dirs[i, 0], ti.f64), ti.cast(dirs[i, 1], ti.f64), ti.cast(dirs[i, 2], ti.f64)
            n32 = _r32(_norm32(d0, d1, d2))
            a0 = _cast_axis(_r32(d0 / n32), c0, o0, res)
            a1 = _cast_axis(_r32(d1 / n32), c1, o1, res)
            a2 = _cast_axis(_r32(d2 / n32), c2, o2, res)
            s0, s1, s2 = ti.cast(a0[0], ti.i32), ti.cast(a1[0], ti.i32), ti.cast(a2[0], ti.i32)
            t0, t1, t2 = a0[1], a1[1], a2[1]
            max_sq = max_range * max_range
            while walk:
                dim = _pick_axis(t0, t1, t2)
                edge = False
                if dim == 0:
                    edge = (s0 < 0 and c0 == 0) or (s0 > 0 and c0 == 65535)
                    if not edge:
                        c0 += s0
                        t0 += a0[2]
                elif dim == 1:
                    edge = (s1 < 0 and c1 == 0) or (s1 > 0 and c1 == 65535)
                    if not edge:
                        c1 += s1
                        t1 += a1[2]
                else:
                    edge = (s2 < 0 and c2 == 0) or (s2 > 0 and c2 == 65535)
                    if not edge:
                        c2 += s2
                        t2 += a2[2]
                if edge:  # the edge of OctoMap's key space: no hit
                    walk = False
                else:
                    x0, x1, x2 = _centre32(c0, res), _centre32(c1, res), _centre32(c2, res)
                    ends[i, 0], ends[i, 1], ends[i, 2] = x0, x1, x2
                    if max_range > 0.0:
                        q0 = _r32(ti.cast(x0, ti.f64) - o0)
                        q1 = _r32(ti.cast(x1, ti.f64) - o1)
                        q2 = _r32(ti.cast(x2, ti.f64) - o2)
                        if (_r32(q0 * q0) + _r32(q1 * q1)) + _r32(q2 * q2) > max_sq:
                            walk = False
                    if walk:
                        v = _box_value(values, c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
                        known = v > ti.f32(-1.0e29)
                        if known and v > thr:
                            hit[i] = 1
                            walk = False
                        elif not known and ignore_unknown == 0:
                            walk = False


@ti.kernel
def _occ_bbox(values: ti.types.ndarray(dtype=ti.f32, ndim=1), n1: ti.i32, n2: ti.i32, thr: ti.f32,
              bbox: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    # min (bbox[0:3]) and max (bbox[3:6]) box index of the voxels with log-odds above thr
    for j in range(values.shape[0]):
        if values[j] > thr:
            i0 = j // (n1 * n2)
            i1 = (j // n2) % n1
            i2 = j % n2
            ti.atomic_min(bbox[0], i0)
            ti.atomic_min(bbox[1], i1)
            ti.atomic_min(bbox[2], i2)
            ti.atomic_max(bbox[3], i0)
            ti.atomic_max(bbox[4], i1)
            ti.atomic_max(bbox[5], i2)


@ti.kernel
def _occ_mask(values: ti.types.ndarray(dtype=ti.f32, ndim=1), n0: ti.i32, n1: ti.i32, n2: ti.i32, s0: ti.i32,
              s1: ti.i32, s2: ti.i32, m0: ti.i32, m1: ti.i32, m2: ti.i32, thr: ti.f32,
              mask: ti.types.ndarray(dtype=ti.u8, ndim=1)):
    # mask of the sub-box starting at box index (s0, s1, s2), shape (m0, m1, m2): 1 where occupied
    for a, b, c in ti.ndrange(m0, m1, m2):
        i0, i1, i2 = s0 + a, s1 + b, s2 + c
        v = ti.u8(0)
        if 0 <= i0 < n0 and 0 <= i1 < n1 and 0 <= i2 < n2:
            if values[(i0 * n1 + i1) * n2 + i2] > thr:
                v = ti.u8(1)
        mask[(ti.cast(a, ti.i64) * m1 + b) * m2 + c] = v


@ti.kernel
def _pool_box(values: ti.types.ndarray(dtype=ti.f32, ndim=1), keys: ti.types.ndarray(dtype=ti.i32, ndim=2), n: ti.i32,
              thr: ti.f32, box: ti.types.ndarray(dtype=ti.i32, ndim=2)):
    # the packed keys of the lowest (box[0]) and highest (box[1]) voxel above thr in pool blocks
    # s < n (box[1, 0] -1: none); a thread a slab (the 64 voxels of one x index a), by atomic
    # minima and maxima (as Warp's)
    for k in range(3):
        box[0, k] = 2147483647
        box[1, k] = -1
    for s, a in ti.ndrange(n, 8):
        lo1, lo2, hi1, hi2 = 8, 8, -1, -1
        for v in range(64):
            if values[s * 512 + a * 64 + v] > thr:
                lo1, lo2 = ti.min(lo1, v // 8), ti.min(lo2, v % 8)
                hi1, hi2 = ti.max(hi1, v // 8), ti.max(hi2, v % 8)
        if hi1 >= 0:
            k0, k1, k2 = keys[s, 0] * 8 + a, keys[s, 1] * 8, keys[s, 2] * 8
            ti.atomic_min(box[0, 0], k0)
            ti.atomic_min(box[0, 1], k1 + lo1)
            ti.atomic_min(box[0, 2], k2 + lo2)
            ti.atomic_max(box[1, 0], k0)
            ti.atomic_max(box[1, 1], k1 + hi1)
            ti.atomic_max(box[1, 2], k2 + hi2)


@ti.kernel
def _pool_mask(values: ti.types.ndarray(dtype=ti.f32, ndim=1), keys: ti.types.ndarray(dtype=ti.i32, ndim=2), n: ti.i32,
               k0: ti.i32, k1: ti.i32, k2: ti.i32, m0: ti.i32, m1: ti.i32, m2: ti.i32, thr: ti.f32,
               mask: ti.types.ndarray(dtype=ti.u8, ndim=1)):
    # the mask of shape (m0, m1, m2), whose voxel (0, 0, 0) has packed key (k0, k1, k2), zeroed
    # (one launch instead of a fill and this), then 1 at the voxels above thr of pool blocks s < n
    # (those outside it skipped)
    for i in range(mask.shape[0]):
        mask[i] = ti.u8(0)
    for s, v in ti.ndrange(n, 512):
        if values[s * 512 + v] > thr:
            a = keys[s, 0] * 8 + v // 64 - k0
            b = keys[s, 1] * 8 + (v // 8) % 8 - k1
            c = keys[s, 2] * 8 + v % 8 - k2
            if 0 <= a < m0 and 0 <= b < m1 and 0 <= c < m2:
                mask[(ti.cast(a, ti.i64) * m1 + b) * m2 + c] = ti.u8(1)


class Volume:
    """Stamps (uint8: 0 untouched, 1 free, 2 occupied in the scan being inserted), block flags
    (uint8 a :data:`BLOCK` voxels: some voxel stamped) and, for a map, float32 log-odds of a box
    of voxels in Taichi ndarrays."""

    def __init__(self, rt, shape, with_values: bool):
        self.on_host = not rt.is_cuda
        self.shape = tuple(int(v) for v in shape)
        cells = int(np.prod(self.shape))
        self.stamp = ti.ndarray(ti.u8, shape=cells)
        self.stamp.fill(0)
        self.flags = ti.ndarray(ti.u8, shape=(cells + BLOCK - 1) // BLOCK)
        self.flags.fill(0)
        self.occ = ti.ndarray(ti.i32, shape=1)
        self._pairs = None  # (window block ids, pool slots) of a block-sparse map's update, written on the device
        self.per_voxel = rt.is_cuda  # the pool update a thread a voxel (GPU) or a block
        self._touched = None  # its touched-block flags
        self.values = None
        if with_values:
            self.values = ti.ndarray(ti.f32, shape=cells)
            self.values.fill(UNKNOWN)
        self.counts = ti.ndarray(ti.i32, shape=7 * SLOTS)

    def points(self, pts: np.ndarray):
        p = np.ascontiguousarray(pts, np.float32)
        if self.on_host:  # Taichi's CPU kernels read a numpy array in place; a ti.ndarray would be a copy
            return p
        t = ti.ndarray(ti.f32, shape=p.shape)
        if p.size:
            t.from_numpy(p)
        return t

    def own(self, pts):
        return own_points(None, pts)

    def mark(self, pts, c: dict, lo) -> None:
        n = pts.shape[0]
        if not n:
            self.counts.fill(0)  # (_mark zeroes them itself otherwise)
            return
        if self.occ.shape[0] < n:
            self.occ = ti.ndarray(ti.i32, shape=n)
        _mark(pts, *c["o"], *c["ko"], *c["num_plus"], *c["num_minus"], c["res"], c["inv_res"], c["max_range"],
              c["max_range32"], *(int(v) for v in lo), *self.shape, self.stamp, self.flags, self.occ, self.counts)
        _mark_occ(self.occ, n, self.stamp, self.flags)

    def apply(self, hit, miss, cmin, cmax) -> None:
        args = (self.stamp, self.flags, self.values, float(hit), float(miss), float(cmin), float(cmax), self.counts)
        if self.on_host:
            _apply_blocks(*args)
        else:
            _apply_voxels(*args)  # (clears the flags too)

    def cast(self, o32: np.ndarray, d32: np.ndarray, lo, res: float, thr, max_range: float, ignore_unknown: bool):
        """(hit (N,) bool, ends (N, 3) float32) of rays through this box's log-odds."""
        n = o32.shape[0]
        hit, ends = ti.ndarray(ti.i32, shape=n), ti.ndarray(ti.f32, shape=(n, 3))
        _cast(self.points(o32), self.points(d32), self.values, *(int(v) for v in lo), *self.shape, float(res),
              1.0 / float(res), float(thr), float(max_range), int(bool(ignore_unknown)), hit, ends)
        return hit.to_numpy().astype(bool), ends.to_numpy()

    def occupied_bbox(self, thr):
        bbox = np.array([2**31 - 1] * 3 + [-1] * 3, np.int32)  # a numpy argument, as points_bounds' outputs
        _occ_bbox(self.values, self.shape[1], self.shape[2], float(thr), bbox)
        return bbox.astype(np.int64)

    def occupied_mask(self, start, shape, thr):
        mask = ti.ndarray(ti.u8, shape=int(np.prod(shape)))
        _occ_mask(self.values, *self.shape, *(int(v) for v in start), *(int(v) for v in shape), float(thr), mask)
        return mask

    def touched_blocks(self, nb, blo, pool) -> None:
        """As Warp's: the touched blocks flagged and counted, their missing index pages marked."""
        n = int(np.prod(nb))
        if self._touched is None or self._touched.shape[0] != n:
            self._touched = ti.ndarray(ti.u8, shape=n)
            self._pairs = (ti.ndarray(ti.i32, shape=n), ti.ndarray(ti.i32, shape=n))
        _touched_blocks(self.stamp, self.flags, self.shape[1], self.shape[2], int(nb[1]), int(nb[2]),
                        *(int(v) for v in blo), pool.top, *pool.top_args(), self._touched, self.counts)

    def update_pool(self, nb, blo, pages, pool, hit, miss, cmin, cmax) -> tuple[np.ndarray, np.ndarray]:
        """As Warp's: pages and slots allocated, the touched blocks applied; (counts, state)."""
        (p0, pn) = pages
        ids, slots = self._pairs
        t = pool.top_args()
        _alloc_pages(pool.top, self.counts, pool.state, *(int(a) - b for a, b in zip(p0, t[:3])),
                     *(int(v) for v in pn), *t[3:], pool.page_capacity)
        _alloc_blocks(self._touched, pool.top, *t, pool.pages, pool.keys, pool.state, *(int(v) for v in blo), int(nb[1]),
                      int(nb[2]), pool.capacity, ids, slots)
        args = (self.shape[1], self.shape[2], int(nb[1]), int(nb[2]), pool.values, float(hit), float(miss),
                float(cmin), float(cmax))
        if self.per_voxel:
            stride = min(APPLY_THREADS, self._touched.shape[0] * 512)
            _apply_pairs(self.stamp, ids, slots, pool.state, *args, stride)
        else:  # the CPU: the pair count read, a thread a pair
            m = int(pool.state.to_numpy()[2])
            if m:
                _apply_pool_blocks(self.stamp, ids, slots, m, *args)
        self.flags.fill(0)
        r = np.empty(7 * SLOTS + INDEX_STATE, np.int32)  # a numpy output, as points_bounds'
        _join_i32(self.counts, pool.state, r)  # counts and state in one read
        return sum_slots(r[: 7 * SLOTS]), r[7 * SLOTS:].astype(np.int64)

    def read_counts(self) -> np.ndarray:
        return sum_slots(self.counts.to_numpy())

    def read_stamps(self) -> np.ndarray:
        return self.stamp.to_numpy()

    def read_values(self) -> np.ndarray:
        return self.values.to_numpy()

    def write_values(self, values: np.ndarray) -> None:
        self.values.from_numpy(np.ascontiguousarray(values, np.float32))


class Pool(TopBox):
    """float32 log-odds of a block-sparse map's blocks (512 voxels each, x-major), UNKNOWN where
    never updated, in one Taichi ndarray that grows by copying on the device; each block's key
    and the block index beside it (as Warp's)."""

    def __init__(self, rt, blocks: int, pages: int = 1):
        cap = max(1, int(blocks))
        self.values = ti.ndarray(ti.f32, shape=cap * 512)
        self.values.fill(UNKNOWN)
        self.keys = ti.ndarray(ti.i32, shape=(cap, 3))
        self.keys.fill(0)
        self.top = ti.ndarray(ti.i32, shape=1)  # an empty box (TopBox) until the first cover
        self.top.fill(-1)
        self.pages = ti.ndarray(ti.i32, shape=max(1, int(pages)) * PAGE_CELLS)
        self.pages.fill(-1)
        self.state = ti.ndarray(ti.i32, shape=INDEX_STATE)
        self.state.fill(0)

    @property
    def capacity(self) -> int:
        return self.values.shape[0] // 512

    @property
    def page_capacity(self) -> int:
        return self.pages.shape[0] // PAGE_CELLS

    def grow(self, blocks: int) -> None:
        new = ti.ndarray(ti.f32, shape=int(blocks) * 512)
        new.fill(UNKNOWN)
        _copy_f32(self.values, new)
        self.values = new
        keys = np.zeros((int(blocks), 3), np.int32)
        keys[: self.keys.shape[0]] = self.keys.to_numpy()
        self.keys = ti.ndarray(ti.i32, shape=keys.shape)
        self.keys.from_numpy(keys)

    def grow_pages(self, pages: int) -> None:
        new = np.full(int(pages) * PAGE_CELLS, -1, np.int32)
        new[: self.pages.shape[0]] = self.pages.to_numpy()
        self.pages = ti.ndarray(ti.i32, shape=new.shape[0])
        self.pages.from_numpy(new)

    def set_state(self, state) -> None:
        self.state.from_numpy(np.asarray(state, np.int32))

    def _top_regrid(self, shape, offset):
        """As :class:`TopBox` asks: a top box of ``shape``, -1 but for the old box's entries (at
        ``offset`` in it; None: none)."""
        new = ti.ndarray(ti.i32, shape=int(np.prod(shape)))
        new.fill(-1)
        if offset is not None:
            _copy_top(self.top, new, int(np.prod(self.top_shape)), *offset, self.top_shape[1], self.top_shape[2],
                      shape[1], shape[2])
        return new

    def read(self, blocks: int) -> np.ndarray:
        return self.values.to_numpy()[: int(blocks) * 512]

    def read_keys(self, blocks: int) -> np.ndarray:
        return self.keys.to_numpy()[: int(blocks)].astype(np.int64)

    def write_index(self, keys: np.ndarray, top: np.ndarray, top_lo, top_shape, pages: np.ndarray, state) -> None:
        """As Warp's."""
        k = np.zeros((self.capacity, 3), np.int32)
        k[: len(keys)] = keys
        self.keys.from_numpy(k)
        self.top = ti.ndarray(ti.i32, shape=len(top))
        self.top.from_numpy(np.asarray(top, np.int32))
        self.top_lo, self.top_shape = tuple(int(v) for v in top_lo), tuple(int(v) for v in top_shape)
        self.pages = ti.ndarray(ti.i32, shape=len(pages))
        self.pages.from_numpy(np.asarray(pages, np.int32))
        self.set_state(state)

    def box_above(self, blocks: int, thr):
        """As Warp's."""
        if not int(blocks):
            return None
        box = np.empty((2, 3), np.int32)  # a numpy output (the kernel sets it first), as points_bounds'
        _pool_box(self.values, self.keys, int(blocks), float(thr), box)
        box = box.astype(np.int64)
        return None if box[1, 0] < 0 else (box[0], box[1])

    def mask(self, blocks: int, key0, shape, thr):
        """As Warp's, flat."""
        mask = ti.ndarray(ti.u8, shape=int(np.prod(shape)))
        _pool_mask(self.values, self.keys, int(blocks), *(int(v) for v in key0), *(int(v) for v in shape), float(thr),
                   mask)
        return mask

    def write(self, values: np.ndarray) -> None:
        v = np.full(self.values.shape[0], UNKNOWN, np.float32)
        v[: values.size] = values
        self.values.from_numpy(v)
