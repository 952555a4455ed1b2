"""Warp scan insertion into a box of voxels (a bounded grid, or a scan's own window).

``_mark``: a thread per point computes OctoMap's ray set-up itself (float32 operations done in
double and rounded, see ``_numpy.scan_constants``), walks ``computeRayKeys``' DDA and stamps
each voxel of the box free (uint8 1; every writer writes the same value, so no atomics) and
flags its block of :data:`BLOCK` voxels, and keeps the index of the point's end voxel;
``_mark_occ`` then stamps those occupied (2), so occupied wins whatever order the threads ran
in and a voxel gets one update per scan. ``_apply`` adds the hit or miss log-odds of each
stamped voxel, clamps and clears the stamp (on a CPU a thread a flagged block, on a GPU a
thread a voxel). Deterministic: no step depends on the order threads run in. Counters are
spread over 64 slots each to keep atomics from queuing on one address.
"""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels._warp_launch import Relauncher
from hpec.kernels.raycast import (
    APPLY_THREADS, COUNT_SLOTS as SLOTS, INDEX_PAGE as PAGE_EDGE, INDEX_SHIFT as SHIFT, INDEX_STATE, KEY_BLOCKS,
    TopBox, bound_chunks, reduce_bounds, sum_slots,
)

wp = import_warp()

UNKNOWN = -1.0e30  # log-odds of a voxel never updated (the host shows NaN)
BLOCK = 256  # voxels (consecutive linear indices) a block flag covers
PAGE_CELLS = PAGE_EDGE**3  # entries of a page of the block index


@wp.func
def _r32(x: wp.float64):
    return wp.float64(wp.float32(x))


@wp.func
def _norm32(x: wp.float64, y: wp.float64, z: wp.float64):
    return wp.sqrt(_r32(_r32(_r32(x * x) + _r32(y * y)) + _r32(z * z)))


@wp.func
def _key(x: wp.float64, inv_res: wp.float64):
    return wp.floor(inv_res * x) + wp.float64(32768.0)


@wp.func
def _inside(k: wp.float64):
    return k >= wp.float64(0.0) and k < wp.float64(65536.0)


@wp.func
def _box_index(c0: int, c1: int, c2: int, lo0: int, lo1: int, lo2: int, n0: int, n1: int, n2: int):
    # the row-major index of key (c0, c1, c2) in the box, -1 outside it
    i0 = c0 - lo0
    i1 = c1 - lo1
    i2 = c2 - lo2
    if i0 < 0 or i0 >= n0 or i1 < 0 or i1 >= n1 or i2 < 0 or i2 >= n2:
        return -1
    return (i0 * n1 + i1) * n2 + i2


@wp.func
def _free(stamp: wp.array(dtype=wp.uint8), flags: wp.array(dtype=wp.uint8), j: int):
    # most voxels near the origin are crossed by many rays: read before the write; every writer
    # of a voxel writes the same 1, so the race is harmless
    if stamp[j] == wp.uint8(0):
        stamp[j] = wp.uint8(1)
        flags[j // BLOCK] = wp.uint8(1)


@wp.func
def _touch(stamp: wp.array(dtype=wp.uint8), flags: wp.array(dtype=wp.uint8), c0: int, c1: int, c2: int, lo0: int,
           lo1: int, lo2: int, n0: int, n1: int, n2: int):
    j = _box_index(c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
    if j < 0:
        return False
    _free(stamp, flags, j)
    return True


@wp.func
def _margin(a: int, b: int, lo: int, n: int):
    # both ends of a ray at least one voxel inside the box along this axis
    return wp.min(a, b) > lo and wp.max(a, b) < lo + n - 1


@wp.func
def _pick_axis(t0: wp.float64, t1: wp.float64, t2: wp.float64):
    # the axis of the smallest tMax, ties as computeRayKeys breaks them (z over y over x)
    if t0 < t1:
        if t0 < t2:
            return 0
    elif t1 < t2:
        return 1
    return 2


@wp.func
def _walk_box(stamp: wp.array(dtype=wp.uint8), flags: wp.array(dtype=wp.uint8), j: int, je: int, j0: int, j1: int,
              j2: int, t0: wp.float64, t1: wp.float64, t2: wp.float64, d0: wp.float64, d1: wp.float64,
              d2: wp.float64, length: wp.float64):
    # The DDA of a ray whose voxels all lie in the box (a walk stays within one voxel of the box
    # spanned by its ends): a running linear index and no bounds checks per axis. Returns
    # True if the index ever left the array (it cannot; counted as clipped, never written).
    cells = stamp.shape[0]
    _free(stamp, flags, j)
    while True:
        # _pick_axis's choice inlined as two conjunctions, its step in the same branches: Warp's
        # CPU code for this form takes ~120 ms where the call and a switch on its result take ~190
        # (the synthetic room's 228^3 box); Taichi's is the same either way
        if t0 < t1 and t0 < t2:
            j = j + j0
            t0 = t0 + d0
        elif t1 <= t0 and t1 < t2:  # not t0 < t1 (no tMax is NaN)
            j = j + j1
            t1 = t1 + d1
        else:
            j = j + j2
            t2 = t2 + d2
        if j == je or wp.min(wp.min(t0, t1), t2) > length:
            break
        if j < 0 or j >= cells:
            return True
        _free(stamp, flags, j)
    return False


@wp.func
def _axis(u: wp.float64, num_plus: wp.float64, num_minus: wp.float64, res: wp.float64):
    # (step, tMax, tDelta) of one axis, as computeRayKeys sets them up
    if u > wp.float64(0.0):
        return 1, num_plus / u, res / u
    if u < wp.float64(0.0):
        return -1, num_minus / u, res / (-u)
    return 0, wp.float64(1.0e300), wp.float64(0.0)


@wp.kernel
def _mark(pts: wp.array2d(dtype=wp.float32), o0: wp.float64, o1: wp.float64, o2: wp.float64, ko0: int, ko1: int,
          ko2: int, np0: wp.float64, np1: wp.float64, np2: wp.float64, nm0: wp.float64, nm1: wp.float64,
          nm2: wp.float64, res: wp.float64, inv_res: wp.float64, max_range: wp.float64, mr32: wp.float64, lo0: int,
          lo1: int, lo2: int, n0: int, n1: int, n2: int, stamp: wp.array(dtype=wp.uint8),
          flags: wp.array(dtype=wp.uint8), occ: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32)):
    i = wp.tid()
    slot = i % 64
    occ[i] = -1
    if not (wp.isfinite(pts[i, 0]) and wp.isfinite(pts[i, 1]) and wp.isfinite(pts[i, 2])):
        wp.atomic_add(counts, 384 + slot, 1)  # device points are not checked on the host
        return
    px = wp.float64(pts[i, 0])
    py = wp.float64(pts[i, 1])
    pz = wp.float64(pts[i, 2])
    dx = _r32(px - o0)
    dy = _r32(py - o1)
    dz = _r32(pz - o2)
    dist = _norm32(dx, dy, dz)
    near = max_range < wp.float64(0.0) or dist <= max_range
    ex = px
    ey = py
    ez = pz
    if not near:
        wp.atomic_add(counts, 64 + slot, 1)
        ln = _r32(dist)
        ex = _r32(o0 + _r32(_r32(dx / ln) * mr32))
        ey = _r32(o1 + _r32(_r32(dy / ln) * mr32))
        ez = _r32(o2 + _r32(_r32(dz / ln) * mr32))
    kp0 = _key(px, inv_res)
    kp1 = _key(py, inv_res)
    kp2 = _key(pz, inv_res)
    inside_p = _inside(kp0) and _inside(kp1) and _inside(kp2)
    if not inside_p:
        wp.atomic_add(counts, slot, 1)
    elif near:
        jo = _box_index(int(kp0), int(kp1), int(kp2), lo0, lo1, lo2, n0, n1, n2)
        occ[i] = jo
        if jo < 0:
            wp.atomic_add(counts, 128 + slot, 1)
    ke0 = _key(ex, inv_res)
    ke1 = _key(ey, inv_res)
    ke2 = _key(ez, inv_res)
    if not (_inside(ke0) and _inside(ke1) and _inside(ke2)):
        return
    e0 = int(ke0)
    e1 = int(ke1)
    e2 = int(ke2)
    if e0 == ko0 and e1 == ko1 and e2 == ko2:
        return
    ddx = _r32(ex - o0)
    ddy = _r32(ey - o1)
    ddz = _r32(ez - o2)
    length = _r32(_norm32(ddx, ddy, ddz))
    s0, t0, d0 = _axis(_r32(ddx / length), np0, nm0, res)
    s1, t1, d1 = _axis(_r32(ddy / length), np1, nm1, res)
    s2, t2, d2 = _axis(_r32(ddz / length), np2, nm2, res)
    if _margin(ko0, e0, lo0, n0) and _margin(ko1, e1, lo1, n1) and _margin(ko2, e2, lo2, n2):
        j = ((ko0 - lo0) * n1 + (ko1 - lo1)) * n2 + (ko2 - lo2)
        je = ((e0 - lo0) * n1 + (e1 - lo1)) * n2 + (e2 - lo2)
        if _walk_box(stamp, flags, j, je, s0 * n1 * n2, s1 * n2, s2, t0, t1, t2, d0, d1, d2, length):
            wp.atomic_add(counts, 192 + slot, 1)
        return
    c0 = ko0
    c1 = ko1
    c2 = ko2
    clipped = not _touch(stamp, flags, c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
    done = bool(False)
    while not done:
        dim = _pick_axis(t0, t1, t2)
        if dim == 0:
            c0 = c0 + s0
            t0 = t0 + d0
        elif dim == 1:
            c1 = c1 + s1
            t1 = t1 + d1
        else:
            c2 = c2 + s2
            t2 = t2 + d2
        if c0 == e0 and c1 == e1 and c2 == e2:
            done = True
        elif wp.min(wp.min(t0, t1), t2) > length:
            done = True
        elif not _touch(stamp, flags, c0, c1, c2, lo0, lo1, lo2, n0, n1, n2):
            clipped = True
    if clipped:
        wp.atomic_add(counts, 192 + slot, 1)


@wp.kernel
def _mark_occ(occ: wp.array(dtype=wp.int32), stamp: wp.array(dtype=wp.uint8), flags: wp.array(dtype=wp.uint8)):
    # after _mark, the occupied stamps of its points' end voxels: occupied (2) beats free
    # whatever order the threads ran in
    j = occ[wp.tid()]
    if j >= 0:
        stamp[j] = wp.uint8(2)
        flags[j // BLOCK] = wp.uint8(1)


@wp.func
def _update(stamp: wp.array(dtype=wp.uint8), values: wp.array(dtype=wp.float32), j: int, vi: int, hit: wp.float32,
            miss: wp.float32, cmin: wp.float32, cmax: wp.float32):
    # stamped voxel j's clamped update of log-odds values[vi]; its stamp cleared for the next
    # scan. 1 if occupied
    occupied = stamp[j] == wp.uint8(2)
    d = miss
    if occupied:
        d = hit
    v = values[vi]
    if v < wp.float32(-1.0e29):
        v = wp.float32(0.0)
    values[vi] = wp.min(wp.max(v + d, cmin), cmax)
    stamp[j] = wp.uint8(0)
    if occupied:
        return 1
    return 0


@wp.func
def _update_run(stamp: wp.array(dtype=wp.uint8), values: wp.array(dtype=wp.float32), j0: int, v0: int, n: int,
                hit: wp.float32, miss: wp.float32, cmin: wp.float32, cmax: wp.float32):
    # _update on the stamped voxels of n consecutive window indices from j0, log-odds from v0;
    # (free, occupied) updated
    n_free = int(0)
    n_occ = int(0)
    for k in range(n):
        if stamp[j0 + k] != wp.uint8(0):
            o = _update(stamp, values, j0 + k, v0 + k, hit, miss, cmin, cmax)
            n_occ += o
            n_free += 1 - o
    return n_free, n_occ


@wp.func
def _add_counts(counts: wp.array(dtype=wp.int32), slot: int, n_free: int, n_occ: int):
    wp.atomic_add(counts, 256 + slot % 64, n_free)
    wp.atomic_add(counts, 320 + slot % 64, n_occ)


@wp.kernel
def _apply_blocks(stamp: wp.array(dtype=wp.uint8), flags: wp.array(dtype=wp.uint8), values: wp.array(dtype=wp.float32),
                  hit: wp.float32, miss: wp.float32, cmin: wp.float32, cmax: wp.float32,
                  counts: wp.array(dtype=wp.int32)):
    # CPU: a thread a block, only the flagged blocks swept (a scan touches ~3 % of a 5 cm box)
    b = wp.tid()
    if flags[b] == wp.uint8(0):
        return
    flags[b] = wp.uint8(0)
    j0 = b * BLOCK
    n_free, n_occ = _update_run(stamp, values, j0, j0, wp.min(BLOCK, stamp.shape[0] - j0), hit, miss, cmin, cmax)
    _add_counts(counts, b, n_free, n_occ)


@wp.kernel
def _apply_voxels(stamp: wp.array(dtype=wp.uint8), flags: wp.array(dtype=wp.uint8), values: wp.array(dtype=wp.float32),
                  hit: wp.float32, miss: wp.float32, cmin: wp.float32, cmax: wp.float32,
                  counts: wp.array(dtype=wp.int32)):
    # GPU: a thread a voxel (the flags are cleared by the host after)
    j = wp.tid()
    if flags[j // BLOCK] != wp.uint8(0) and stamp[j] != wp.uint8(0):
        o = _update(stamp, values, j, j, hit, miss, cmin, cmax)
        wp.atomic_add(counts, 256 + 64 * o + j % 64, 1)


@wp.func
def _block_base(b: int, n1: int, n2: int, nb1: int, nb2: int):
    # window index of voxel 0 of the window's 8^3 block b
    b0 = b // (nb1 * nb2)
    b1 = (b // nb2) % nb1
    b2 = b % nb2
    return ((b0 * 8) * n1 + b1 * 8) * n2 + b2 * 8


@wp.func
def _row(r: int, n1: int, n2: int):
    # offset of row r (0..63, x-major) of a block from its voxel 0
    return (r // 8) * n1 * n2 + (r % 8) * n2


@wp.func
def _block_voxel(b: int, v: int, n1: int, n2: int, nb1: int, nb2: int):
    # window index of voxel v (x-major, 0..511) of the window's 8^3 block b
    return _block_base(b, n1, n2, nb1, nb2) + _row(v // 8, n1, n2) + v % 8


@wp.func
def _page(k0: int, k1: int, k2: int, t0: int, t1: int, t2: int, tn1: int, tn2: int):
    # the top box's entry of block key (k0, k1, k2) (keys >= 0, paged from -SHIFT), the box's
    # entry 0 page (t0, t1, t2), tn1 x tn2 entries a slab
    return ((((k0 + SHIFT) // PAGE_EDGE) - t0) * tn1 + ((k1 + SHIFT) // PAGE_EDGE) - t1) * tn2 + (
        (k2 + SHIFT) // PAGE_EDGE) - t2


@wp.func
def _page_entry(k0: int, k1: int, k2: int):
    # the block's entry in its page of the index
    return (((k0 + SHIFT) % PAGE_EDGE) * PAGE_EDGE + (k1 + SHIFT) % PAGE_EDGE) * PAGE_EDGE + (k2 + SHIFT) % PAGE_EDGE


@wp.func
def _window_key(b: int, bl0: int, bl1: int, bl2: int, nb1: int, nb2: int):
    # the block key of the window's block b (block 0's key (bl0, bl1, bl2), nb1 x nb2 blocks a slab)
    return bl0 + b // (nb1 * nb2), bl1 + (b // nb2) % nb1, bl2 + b % nb2


@wp.func
def _in_keys(k0: int, k1: int, k2: int):
    return wp.min(wp.min(k0, k1), k2) >= 0 and wp.max(wp.max(k0, k1), k2) < KEY_BLOCKS


@wp.kernel
def _touched_blocks(stamp: wp.array(dtype=wp.uint8), flags: wp.array(dtype=wp.uint8), n1: int, n2: int, nb1: int,
                    nb2: int, bl0: int, bl1: int, bl2: int, top: wp.array(dtype=wp.int32), t0: int, t1: int,
                    t2: int, tn1: int, tn2: int, touched: wp.array(dtype=wp.uint8), counts: wp.array(dtype=wp.int32)):
    # a thread a slab (8 rows of 8 voxels, one x index a) of each of the window's 8^3 blocks
    # b (rows looked at only where the block flags of their ends are set): its stamped voxels
    # counted free / occupied (the report's updates: each stamped voxel gets one), so the
    # counts are whole before the update; a slab with one flags its block touched (1; the
    # flags zeroed before) and marks the block's index page wanted (-2) where missing (every
    # writer writes the same values). The window's block 0 has block key (bl0, bl1, bl2); a
    # touched block outside OctoMap's keys or the top box (neither can be: no ray reaches there,
    # the host covers the window) is counted as a ray that left the window, so nothing is
    # applied. A thread a block ran 128 dependent flag loads on ~6 warps an SM
    b, a = wp.tid()
    n_free = int(0)
    n_occ = int(0)
    base = _block_base(b, n1, n2, nb1, nb2) + a * n1 * n2
    for r in range(8):
        j = base + r * n2
        if flags[j // BLOCK] != wp.uint8(0) or flags[(j + 7) // BLOCK] != wp.uint8(0):
            for k in range(8):
                st = stamp[j + k]
                if st == wp.uint8(2):
                    n_occ += 1
                elif st != wp.uint8(0):
                    n_free += 1
    if n_free + n_occ > 0:
        _add_counts(counts, b * 8 + a, n_free, n_occ)
        touched[b] = wp.uint8(1)
        k0, k1, k2 = _window_key(b, bl0, bl1, bl2, nb1, nb2)
        p = _page(k0, k1, k2, t0, t1, t2, tn1, tn2)
        if _in_keys(k0, k1, k2) and p >= 0 and p < top.shape[0]:
            if top[p] == -1:
                top[p] = -2
        else:
            wp.atomic_add(counts, 3 * SLOTS + b % SLOTS, 1)


@wp.kernel
def _alloc_pages(top: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32), state: wp.array(dtype=wp.int32),
                 p0: int, p1: int, p2: int, pn1: int, pn2: int, tn1: int, tn2: int, page_cap: int):
    # a thread a top entry of the window's pages (from the top box's entry (p0, p1, p2), pn1 x
    # pn2 a slab; the box tn1 x tn2 a slab):
    # a page for each one wanted, numbered by an atomic counter (state[1]) while there is
    # room (page_cap), refused and counted otherwise (state[4]). The scan's window check (rays
    # and points that left it, counts 2 and 3) goes to state[5]; where it failed nothing is
    # allocated and the wanted marks are undone. Thread 0 clears the scan's pair count
    t = wp.tid()
    bad = int(0)
    for s in range(2 * SLOTS, 4 * SLOTS):
        bad += counts[s]
    if t == 0:
        state[2] = 0
        state[5] = bad
    p = ((p0 + t // (pn1 * pn2)) * tn1 + p1 + (t // pn2) % pn1) * tn2 + p2 + t % pn2
    if top[p] == -2:
        if bad != 0:
            top[p] = -1
        else:
            q = wp.atomic_add(state, 1, 1)
            if q < page_cap:
                top[p] = q
            else:
                wp.atomic_add(state, 4, 1)


@wp.kernel
def _alloc_blocks(touched: wp.array(dtype=wp.uint8), top: wp.array(dtype=wp.int32), t0: int, t1: int, t2: int,
                  tn1: int, tn2: int, pages: wp.array(dtype=wp.int32), keys: wp.array2d(dtype=wp.int32),
                  state: wp.array(dtype=wp.int32), bl0: int, bl1: int, bl2: int, nb1: int, nb2: int, cap: int,
                  ids: wp.array(dtype=wp.int32), slots: wp.array(dtype=wp.int32)):
    # a thread a window block: a touched one's pool slot from the index, a new block numbered
    # by an atomic counter (state[0]) while the pool has room (cap; refused and counted in
    # state[3] otherwise, and left touched for the next try, as is a block whose page was
    # refused), its key kept (keys[slot]); the (block, slot) pair appended (state[2]) for the
    # update and the block's touched flag cleared. Nothing where the window check failed.
    # Slots are handed out in the order threads get there: the map's contents do not depend on it
    b = wp.tid()
    if touched[b] == wp.uint8(0) or state[5] != 0:
        return
    k0, k1, k2 = _window_key(b, bl0, bl1, bl2, nb1, nb2)
    q = top[_page(k0, k1, k2, t0, t1, t2, tn1, tn2)]
    if q < 0:
        return
    e = q * PAGE_CELLS + _page_entry(k0, k1, k2)
    s = pages[e]
    if s < 0:
        s = wp.atomic_add(state, 0, 1)
        if s >= cap:
            wp.atomic_add(state, 3, 1)
            return
        pages[e] = s
        keys[s, 0] = k0
        keys[s, 1] = k1
        keys[s, 2] = k2
    t = wp.atomic_add(state, 2, 1)
    ids[t] = b
    slots[t] = s
    touched[b] = wp.uint8(0)


@wp.func
def _pool_voxel(stamp: wp.array(dtype=wp.uint8), ids: wp.array(dtype=wp.int32), slots: wp.array(dtype=wp.int32),
                t: int, v: int, n1: int, n2: int, nb1: int, nb2: int, values: wp.array(dtype=wp.float32),
                hit: wp.float32, miss: wp.float32, cmin: wp.float32, cmax: wp.float32):
    # voxel v of touched window block ids[t] into pool block slots[t]
    j = _block_voxel(int(ids[t]), v, n1, n2, nb1, nb2)
    if stamp[j] != wp.uint8(0):
        _update(stamp, values, j, int(slots[t]) * 512 + v, hit, miss, cmin, cmax)


@wp.kernel
def _apply_pool_blocks(stamp: wp.array(dtype=wp.uint8), ids: wp.array(dtype=wp.int32), slots: wp.array(dtype=wp.int32),
                       n1: int, n2: int, nb1: int, nb2: int, values: wp.array(dtype=wp.float32), hit: wp.float32,
                       miss: wp.float32, cmin: wp.float32, cmax: wp.float32):
    # CPU: a thread a touched block, its rows of 8 found once (the counts: _touched_blocks')
    t = wp.tid()
    base = int(slots[t]) * 512
    b0 = _block_base(int(ids[t]), n1, n2, nb1, nb2)
    for r in range(64):
        _update_run(stamp, values, b0 + _row(r, n1, n2), base + r * 8, 8, hit, miss, cmin, cmax)


@wp.kernel
def _copy_top(old: wp.array(dtype=wp.int32), grown: wp.array(dtype=wp.int32), o0: int, o1: int, o2: int, on1: int,
              on2: int, nn1: int, nn2: int):
    # a thread an entry of the old top box (on1 x on2 a slab) into the grown one (nn1 x nn2),
    # where the old box's entry 0 lies at (o0, o1, o2)
    t = wp.tid()
    grown[((o0 + t // (on1 * on2)) * nn1 + o1 + (t // on2) % on1) * nn2 + o2 + t % on2] = old[t]


@wp.kernel
def _apply_pairs(stamp: wp.array(dtype=wp.uint8), ids: wp.array(dtype=wp.int32), slots: wp.array(dtype=wp.int32),
                 state: wp.array(dtype=wp.int32), n1: int, n2: int, nb1: int, nb2: int,
                 values: wp.array(dtype=wp.float32), hit: wp.float32, miss: wp.float32, cmin: wp.float32,
                 cmax: wp.float32, stride: int):
    # GPU: a thread a voxel of the pairs _alloc_blocks appended (state[2] of them, a count the
    # host never reads): ``stride`` threads, each stepping through the voxels ``stride`` apart
    i = wp.tid()
    m = state[2] * 512
    while i < m:
        _pool_voxel(stamp, ids, slots, i // 512, i % 512, n1, n2, nb1, nb2, values, hit, miss, cmin, cmax)
        i += stride


@wp.func
def _box_value(values: wp.array(dtype=wp.float32), c0: int, c1: int, c2: int, lo0: int, lo1: int, lo2: int, n0: int,
               n1: int, n2: int):
    # a voxel's log-odds, UNKNOWN outside the box
    j = _box_index(c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
    if j < 0:
        return wp.float32(UNKNOWN)
    return values[j]


@wp.func
def _centre32(k: int, res: wp.float64):
    return wp.float32((wp.float64(k - 32768) + wp.float64(0.5)) * res)


@wp.func
def _cast_axis(u: wp.float64, k: int, o: wp.float64, res: wp.float64):
    # (step, tMax, tDelta) of one axis, as the numpy cast_ray sets them up
    if u > wp.float64(0.0):
        border = (wp.float64(k - 32768) + wp.float64(0.5)) * res + res * wp.float64(0.5)
        return 1, (border - o) / u, res / u
    if u < wp.float64(0.0):
        border = (wp.float64(k - 32768) + wp.float64(0.5)) * res + (-res) * wp.float64(0.5)
        return -1, (border - o) / u, res / (-u)
    return 0, wp.float64(1.7976931348623157e308), wp.float64(1.7976931348623157e308)


@wp.kernel
def _cast(org: wp.array2d(dtype=wp.float32), dirs: wp.array2d(dtype=wp.float32), values: wp.array(dtype=wp.float32),
          lo0: int, lo1: int, lo2: int, n0: int, n1: int, n2: int, res: wp.float64, inv_res: wp.float64,
          thr: wp.float32, max_range: wp.float64, ignore_unknown: int, hit: wp.array(dtype=wp.int32),
          ends: wp.array2d(dtype=wp.float32)):
    # One ray a thread, the numpy cast_ray's arithmetic step for step (module docstring there).
    i = wp.tid()
    o0 = wp.float64(org[i, 0])
    o1 = wp.float64(org[i, 1])
    o2 = wp.float64(org[i, 2])
    c0 = int(_key(o0, inv_res))
    c1 = int(_key(o1, inv_res))
    c2 = int(_key(o2, inv_res))
    ends[i, 0] = _centre32(c0, res)
    ends[i, 1] = _centre32(c1, res)
    ends[i, 2] = _centre32(c2, res)
    hit[i] = 0
    v = _box_value(values, c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
    known = v > wp.float32(-1.0e29)
    if known and v > thr:
        hit[i] = 1
        return
    if not known and ignore_unknown == 0:
        return
    d0 = wp.float64(dirs[i, 0])
    d1 = wp.float64(dirs[i, 1])
    d2 = wp.float64(dirs[i, 2])
    n32 = _r32(_norm32(d0, d1, d2))
    s0, t0, e0 = _cast_axis(_r32(d0 / n32), c0, o0, res)
    s1, t1, e1 = _cast_axis(_r32(d1 / n32), c1, o1, res)
    s2, t2, e2 = _cast_axis(_r32(d2 / n32), c2, o2, res)
    max_sq = max_range * max_range
    while True:
        dim = _pick_axis(t0, t1, t2)
        if dim == 0:
            if (s0 < 0 and c0 == 0) or (s0 > 0 and c0 == 65535):
                return  # the edge of OctoMap's key space: no hit
            c0 = c0 + s0
            t0 = t0 + e0
        elif dim == 1:
            if (s1 < 0 and c1 == 0) or (s1 > 0 and c1 == 65535):
                return
            c1 = c1 + s1
            t1 = t1 + e1
        else:
            if (s2 < 0 and c2 == 0) or (s2 > 0 and c2 == 65535):
                return
            c2 = c2 + s2
            t2 = t2 + e2
        x0 = _centre32(c0, res)
        x1 = _centre32(c1, res)
        x2 = _centre32(c2, res)
        ends[i, 0] = x0
        ends[i, 1] = x1
        ends[i, 2] = x2
        if max_range > wp.float64(0.0):
            q0 = _r32(wp.float64(x0) - o0)
            q1 = _r32(wp.float64(x1) - o1)
            q2 = _r32(wp.float64(x2) - o2)
            if (_r32(q0 * q0) + _r32(q1 * q1)) + _r32(q2 * q2) > max_sq:
                return
        v = _box_value(values, c0, c1, c2, lo0, lo1, lo2, n0, n1, n2)
        known = v > wp.float32(-1.0e29)
        if known and v > thr:
            hit[i] = 1
            return
        if not known and ignore_unknown == 0:
            return


@wp.kernel
def _occ_bbox(values: wp.array(dtype=wp.float32), n1: int, n2: int, thr: wp.float32, bbox: wp.array(dtype=wp.int32)):
    # min (bbox[0:3]) and max (bbox[3:6]) box index of the voxels with log-odds above thr
    j = wp.tid()
    if values[j] > thr:
        i0 = j // (n1 * n2)
        i1 = (j // n2) % n1
        i2 = j % n2
        wp.atomic_min(bbox, 0, i0)
        wp.atomic_min(bbox, 1, i1)
        wp.atomic_min(bbox, 2, i2)
        wp.atomic_max(bbox, 3, i0)
        wp.atomic_max(bbox, 4, i1)
        wp.atomic_max(bbox, 5, i2)


@wp.kernel
def _occ_mask(values: wp.array(dtype=wp.float32), n0: int, n1: int, n2: int, s0: int, s1: int, s2: int, thr: wp.float32,
              mask: wp.array3d(dtype=wp.uint8)):
    # mask of the sub-box starting at box index (s0, s1, s2): 1 where occupied
    a, b, c = wp.tid()
    i0 = s0 + a
    i1 = s1 + b
    i2 = s2 + c
    v = wp.uint8(0)
    if i0 >= 0 and i0 < n0 and i1 >= 0 and i1 < n1 and i2 >= 0 and i2 < n2:
        if values[(i0 * n1 + i1) * n2 + i2] > thr:
            v = wp.uint8(1)
    mask[a, b, c] = v


@wp.kernel
def _pool_box_init(box: wp.array2d(dtype=wp.int32)):
    for k in range(3):
        box[0, k] = 2147483647
        box[1, k] = -1


@wp.kernel
def _pool_box(values: wp.array(dtype=wp.float32), keys: wp.array2d(dtype=wp.int32), thr: wp.float32,
              box: wp.array2d(dtype=wp.int32)):
    # the packed keys of the lowest (box[0]) and highest (box[1]) voxel above thr in any of the
    # first blocks (box[1, 0] -1: none), set by _pool_box_init; a thread a slab (the 64 voxels of
    # one x index a) of block s, by atomic minima and maxima (the same result in any order)
    s, a = wp.tid()
    lo1 = int(8)
    lo2 = int(8)
    hi1 = int(-1)
    hi2 = int(-1)
    base = s * 512 + a * 64
    for v in range(64):
        if values[base + v] > thr:
            b = v // 8
            c = v % 8
            lo1 = wp.min(lo1, b)
            lo2 = wp.min(lo2, c)
            hi1 = wp.max(hi1, b)
            hi2 = wp.max(hi2, c)
    if hi1 >= 0:
        k0 = keys[s, 0] * 8 + a
        k1 = keys[s, 1] * 8
        k2 = keys[s, 2] * 8
        wp.atomic_min(box, 0, 0, k0)
        wp.atomic_min(box, 0, 1, k1 + lo1)
        wp.atomic_min(box, 0, 2, k2 + lo2)
        wp.atomic_max(box, 1, 0, k0)
        wp.atomic_max(box, 1, 1, k1 + hi1)
        wp.atomic_max(box, 1, 2, k2 + hi2)


@wp.kernel
def _pool_mask(values: wp.array(dtype=wp.float32), keys: wp.array2d(dtype=wp.int32), k0: int, k1: int, k2: int,
               thr: wp.float32, step: int, mask: wp.array3d(dtype=wp.uint8)):
    # 1 in the (zeroed) mask, whose voxel (0, 0, 0) has packed key (k0, k1, k2), at the voxels
    # above thr of pool block s (those outside the mask skipped); a thread ``step`` voxels of a
    # block (a voxel on a GPU; a slab of 64 on the CPU, where a thread's overhead is a call)
    s, t = wp.tid()
    for v in range(t * step, t * step + step):
        if values[s * 512 + v] > thr:
            a = keys[s, 0] * 8 + v // 64 - k0
            b = keys[s, 1] * 8 + (v // 8) % 8 - k1
            c = keys[s, 2] * 8 + v % 8 - k2
            if a >= 0 and b >= 0 and c >= 0 and a < mask.shape[0] and b < mask.shape[1] and c < mask.shape[2]:
                mask[a, b, c] = wp.uint8(1)


def _read(cache: dict, dev, **arrays) -> list[np.ndarray]:
    """Host views of device arrays on ``dev``, in the order given (an ``(array, rows)`` pair
    reads only its first rows): on a GPU copied into pinned host buffers (one a name, kept in
    ``cache`` for the next read and grown only when too small) and one wait on the current
    stream for all of them (``.numpy()`` would allocate and wait each); on the CPU the arrays
    themselves. Valid until the next read of the same name."""
    arrays = {k: v if isinstance(v, tuple) else (v, v.shape[0]) for k, v in arrays.items()}
    if str(dev).startswith("cpu"):
        return [a.numpy()[:rows] for a, rows in arrays.values()]
    out = []
    for name, (a, rows) in arrays.items():
        h = cache.get(name)
        if h is None or h.shape[0] < a.shape[0] or h.shape[1:] != a.shape[1:] or h.dtype != a.dtype:
            h = cache[name] = wp.empty(a.shape, dtype=a.dtype, device="cpu", pinned=True)
        if rows:
            wp.copy(h, a, count=rows * (a.size // max(1, a.shape[0])))
        out.append((h, rows))
    wp.synchronize_stream(wp.get_stream(dev))
    return [h.numpy()[:rows] for h, rows in out]


class Volume:
    """Stamps (uint8: 0 untouched, 1 free, 2 occupied in the scan being inserted), block flags
    (uint8 a :data:`BLOCK` voxels: some voxel stamped) and, for a map, float32 log-odds of a box
    of voxels on one Warp device."""

    def __init__(self, rt, shape, with_values: bool):
        self.dev = rt.device
        self.shape = tuple(int(v) for v in shape)
        cells = int(np.prod(self.shape))
        self.stamp = wp.zeros(cells, dtype=wp.uint8, device=self.dev)
        self.flags = wp.zeros((cells + BLOCK - 1) // BLOCK, dtype=wp.uint8, device=self.dev)
        self.occ = wp.zeros(0, dtype=wp.int32, device=self.dev)
        self._touched = None  # a block-sparse map's touched-block flags, kept between scans
        self._pairs = None  # its update's (window block ids, pool slots), written on the device
        self.per_voxel = not str(self.dev).startswith("cpu")  # the pool update a thread a voxel (GPU) or a block
        self._host = {}  # pinned host copies of device arrays read back each scan (CUDA)
        self.values = wp.full(cells, UNKNOWN, dtype=wp.float32, device=self.dev) if with_values else None
        self.counts = wp.zeros(7 * SLOTS, dtype=wp.int32, device=self.dev)
        self._bbox = self._bbox0 = None  # occupied_bbox's result and the value it starts from
        self.launch = Relauncher().launch  # a frame's launches recorded once, only changed arguments set

    def points(self, pts: np.ndarray):
        # on the CPU the kernel reads the numpy array in place (it never writes it); a copy otherwise
        return wp.array(np.ascontiguousarray(pts, np.float32), dtype=wp.float32, device=self.dev,
                        copy=not str(self.dev).startswith("cpu"))

    def own(self, pts):
        return own_points(self.dev, pts)

    def mark(self, pts, c: dict, lo) -> None:
        self.counts.zero_()
        n = pts.shape[0]
        if n:
            if self.occ.shape[0] < n:
                self.occ = wp.empty(n, dtype=wp.int32, device=self.dev)
            self.launch(_mark, n, [pts, *c["o"], *c["ko"], *c["num_plus"], *c["num_minus"], c["res"], c["inv_res"],
                                   c["max_range"], c["max_range32"], *(int(v) for v in lo), *self.shape, self.stamp,
                                   self.flags, self.occ, self.counts], self.dev)
            self.launch(_mark_occ, n, [self.occ, self.stamp, self.flags], self.dev)

    def apply(self, hit, miss, cmin, cmax) -> None:
        args = [self.stamp, self.flags, self.values, float(hit), float(miss), float(cmin), float(cmax), self.counts]
        if str(self.dev).startswith("cpu"):
            self.launch(_apply_blocks, self.flags.shape[0], args, self.dev)
        else:
            self.launch(_apply_voxels, self.stamp.shape[0], args, self.dev)
            self.flags.zero_()

    def cast(self, o32: np.ndarray, d32: np.ndarray, lo, res: float, thr, max_range: float, ignore_unknown: bool):
        """(hit (N,) bool, ends (N, 3) float32) of rays through this box's log-odds."""
        n = o32.shape[0]
        hit = wp.zeros(n, dtype=wp.int32, device=self.dev)
        ends = wp.zeros((n, 3), dtype=wp.float32, device=self.dev)
        wp.launch(_cast, dim=n, device=self.dev,
                  inputs=[wp.array(o32, dtype=wp.float32, device=self.dev), wp.array(d32, dtype=wp.float32, device=self.dev),
                          self.values, *(int(v) for v in lo), *self.shape, float(res), 1.0 / float(res), float(thr),
                          float(max_range), int(bool(ignore_unknown)), hit, ends])
        return hit.numpy().astype(bool), ends.numpy()

    def occupied_bbox(self, thr):
        if self._bbox is None:
            self._bbox0 = wp.array(np.array([2**31 - 1] * 3 + [-1] * 3, np.int32), dtype=wp.int32, device=self.dev)
            self._bbox = wp.empty(6, dtype=wp.int32, device=self.dev)
        wp.copy(self._bbox, self._bbox0)
        self.launch(_occ_bbox, self.values.shape[0], [self.values, self.shape[1], self.shape[2], float(thr), self._bbox],
                    self.dev)
        return self._bbox.numpy().astype(np.int64)

    def occupied_mask(self, start, shape, thr):
        mask = wp.empty(tuple(int(v) for v in shape), dtype=wp.uint8, device=self.dev)
        self.launch(_occ_mask, mask.shape, [self.values, *self.shape, *(int(v) for v in start), float(thr), mask],
                    self.dev)
        return mask

    def touched_blocks(self, nb, blo, pool) -> None:
        """Flag the window's 8^3 blocks (``nb`` per axis, the shape a multiple of 8; block 0
        has block key ``blo``) with a stamped voxel, count the scan's free and occupied updates
        and mark the missing index pages of ``pool`` the touched blocks need. Nothing waits."""
        n = int(np.prod(nb))
        if self._touched is None or self._touched.shape[0] != n:
            self._touched = wp.empty(n, dtype=wp.uint8, device=self.dev)
            self._pairs = tuple(wp.empty(n, dtype=wp.int32, device=self.dev) for _ in range(2))
        self._touched.zero_()
        self.launch(_touched_blocks, (n, 8), [self.stamp, self.flags, self.shape[1], self.shape[2], int(nb[1]),
                                              int(nb[2]), *(int(v) for v in blo), pool.top, *pool.top_args(),
                                              self._touched, self.counts], self.dev)

    def update_pool(self, nb, blo, pages, pool, hit, miss, cmin, cmax) -> tuple[np.ndarray, np.ndarray]:
        """After :meth:`touched_blocks`: the index's pages (``pages``: (first page (3,), pages
        per axis (3,)) around the window) and pool slots for the touched blocks allocated on the
        device, their stamped voxels applied into the pool (stamps and flags cleared). Returns
        the scan's counts (as :meth:`read_counts`) and the index state (int64), one read. A
        block the pool or the index had no room for is left touched and counted in the state:
        grow the pool and call again."""
        (p0, pn) = pages  # absolute pages, inside the pool's top box
        ids, slots = self._pairs
        n = self._touched.shape[0]
        t = pool.top_args()
        self.launch(_alloc_pages, int(np.prod(pn)), [pool.top, self.counts, pool.state,
                                                     *(int(a) - b for a, b in zip(p0, t[:3])), int(pn[1]), int(pn[2]),
                                                     *t[3:], pool.page_capacity], self.dev)
        self.launch(_alloc_blocks, n, [self._touched, pool.top, *t, pool.pages, pool.keys, pool.state,
                                       *(int(v) for v in blo), int(nb[1]), int(nb[2]), pool.capacity, ids, slots],
                    self.dev)
        args = [self.stamp, ids, slots, self.shape[1], self.shape[2], int(nb[1]), int(nb[2]), pool.values,
                float(hit), float(miss), float(cmin), float(cmax)]
        if self.per_voxel:
            stride = min(APPLY_THREADS, n * 512)
            self.launch(_apply_pairs, stride, args[:3] + [pool.state] + args[3:] + [stride], self.dev)
        else:  # the CPU: the pair count read in place, a thread a pair
            m = int(pool.state.numpy()[2])
            if m:
                self.launch(_apply_pool_blocks, m, args, self.dev)
        self.flags.zero_()
        counts, state = _read(self._host, self.dev, counts=self.counts, state=pool.state)
        return sum_slots(counts), state.astype(np.int64)

    def read_counts(self) -> np.ndarray:
        return sum_slots(_read(self._host, self.dev, counts=self.counts)[0])

    def read_stamps(self) -> np.ndarray:
        return self.stamp.numpy()

    def read_values(self) -> np.ndarray:
        return self.values.numpy()

    def write_values(self, values: np.ndarray) -> None:
        self.values.assign(wp.array(np.ascontiguousarray(values, np.float32), dtype=wp.float32, device=self.dev))


@wp.kernel
def _bounds(pts: wp.array2d(dtype=wp.float32), b: wp.array2d(dtype=wp.float32), finite: wp.array(dtype=wp.int32),
            chunk: int):
    # as the Taichi kernel: per chunk of ``chunk`` consecutive points, the min and max of its
    # finite points and their count; no atomics (the host reduces)
    c = wp.tid()
    n = pts.shape[0]
    inf = wp.inf
    lo = wp.vec3(inf, inf, inf)
    hi = wp.vec3(-inf, -inf, -inf)
    k = int(0)
    for i in range(c * chunk, wp.min(c * chunk + chunk, n)):
        p = wp.vec3(pts[i, 0], pts[i, 1], pts[i, 2])
        if wp.isfinite(p):
            k += 1
            lo = wp.min(lo, p)
            hi = wp.max(hi, p)
    for a in range(3):
        b[c, a] = lo[a]
        b[c, 3 + a] = hi[a]
    finite[c] = k


def points_bounds(pts):
    """(min (3,), max (3,), finite count) of device points' finite rows, float32 on the host."""
    chunks, chunk = bound_chunks(int(pts.shape[0]))
    b = wp.empty((chunks, 6), dtype=wp.float32, device=pts.device)
    finite = wp.empty(chunks, dtype=wp.int32, device=pts.device)
    wp.launch(_bounds, dim=chunks, device=pts.device, inputs=[pts, b, finite, chunk])
    return reduce_bounds(b.numpy(), finite.numpy())


def upload_points(dev, pts: np.ndarray):
    """A float32 (N, 3) Warp array on ``dev`` holding ``pts`` (a copy, on the CPU too)."""
    return wp.array(np.ascontiguousarray(pts, np.float32).reshape(-1, 3), dtype=wp.float32, device=dev)


def own_points(dev, pts):
    """``pts`` if it is a Warp array (None if it is not); it must be float32 (N, 3) on ``dev``."""
    if not isinstance(pts, wp.array):
        return None
    if wp.get_device(pts.device) != wp.get_device(dev):
        raise ValueError(f"points are a Warp array on {pts.device}, the map is on {dev}")
    if pts.dtype != wp.float32 or pts.ndim != 2 or pts.shape[1] != 3:
        raise TypeError(f"device points must be a float32 (N, 3) Warp array, got {wp.types.type_repr(pts.dtype)} "
                        f"{tuple(pts.shape)}")
    return pts


class Pool(TopBox):
    """float32 log-odds of a block-sparse map's blocks (512 voxels each, x-major), UNKNOWN where
    never updated, in one Warp array that grows by copying on the device; each block's key
    (int32 (3,), by slot) and the block index (see ``raycast.INDEX_PAGE``) beside it."""

    def __init__(self, rt, blocks: int, pages: int = 1):
        self.dev = rt.device
        cap = max(1, int(blocks))
        self.values = wp.full(cap * 512, UNKNOWN, dtype=wp.float32, device=self.dev)
        self.keys = wp.zeros((cap, 3), dtype=wp.int32, device=self.dev)
        self.top = wp.full(1, -1, dtype=wp.int32, device=self.dev)  # an empty box (TopBox) until the first cover
        self.pages = wp.full(max(1, int(pages)) * PAGE_CELLS, -1, dtype=wp.int32, device=self.dev)
        self.state = wp.zeros(INDEX_STATE, dtype=wp.int32, device=self.dev)
        self._box = wp.empty((2, 3), dtype=wp.int32, device=self.dev)  # box_above's output
        self._host = {}  # its pinned host copy (CUDA)
        self.launch = Relauncher().launch

    @property
    def capacity(self) -> int:
        return self.values.shape[0] // 512

    @property
    def page_capacity(self) -> int:
        return self.pages.shape[0] // PAGE_CELLS

    def grow(self, blocks: int) -> None:
        new = wp.full(int(blocks) * 512, UNKNOWN, dtype=wp.float32, device=self.dev)
        wp.copy(new, self.values, count=self.values.shape[0])
        self.values = new
        keys = wp.zeros((int(blocks), 3), dtype=wp.int32, device=self.dev)
        wp.copy(keys, self.keys, count=self.keys.size)
        self.keys = keys

    def grow_pages(self, pages: int) -> None:
        new = wp.full(int(pages) * PAGE_CELLS, -1, dtype=wp.int32, device=self.dev)
        wp.copy(new, self.pages, count=self.pages.shape[0])
        self.pages = new

    def set_state(self, state) -> None:
        self.state.assign(np.asarray(state, np.int32))

    def _top_regrid(self, shape, offset):
        """As :class:`TopBox` asks: a top box of ``shape``, -1 but for the old box's entries (at
        ``offset`` in it; None: none)."""
        new = wp.full(int(np.prod(shape)), -1, dtype=wp.int32, device=self.dev)
        if offset is not None:
            wp.launch(_copy_top, dim=int(np.prod(self.top_shape)), device=self.dev,
                      inputs=[self.top, new, *offset, self.top_shape[1], self.top_shape[2], shape[1], shape[2]])
        return new

    def read(self, blocks: int) -> np.ndarray:
        return self.values.numpy()[: int(blocks) * 512]

    def read_keys(self, blocks: int) -> np.ndarray:
        """(blocks, 3) int64 block keys of the first ``blocks`` slots."""
        return self.keys.numpy()[: int(blocks)].astype(np.int64)

    def write_index(self, keys: np.ndarray, top: np.ndarray, top_lo, top_shape, pages: np.ndarray, state) -> None:
        """Replace the index: block keys by slot (n, 3), the top box (its entries, flat, its
        entry 0's page and its shape), pages (a whole number of pages) and state."""
        k = np.zeros((self.capacity, 3), np.int32)
        k[: len(keys)] = keys
        self.keys.assign(k)
        self.top = wp.array(np.asarray(top, np.int32), dtype=wp.int32, device=self.dev)
        self.top_lo, self.top_shape = tuple(int(v) for v in top_lo), tuple(int(v) for v in top_shape)
        self.pages = wp.array(np.asarray(pages, np.int32), dtype=wp.int32, device=self.dev)
        self.set_state(state)

    def box_above(self, blocks: int, thr):
        """(lowest, highest) packed keys (3,) int64 of the voxels above ``thr`` in the first
        ``blocks`` blocks, or None where there are none: one read of six numbers."""
        n = int(blocks)
        if not n:
            return None
        self.launch(_pool_box_init, 1, [self._box], self.dev)
        self.launch(_pool_box, (n, 8), [self.values, self.keys, float(thr), self._box], self.dev)
        (box,) = _read(self._host, self.dev, box=self._box)
        return None if box[1, 0] < 0 else (box[0].astype(np.int64), box[1].astype(np.int64))

    def mask(self, blocks: int, key0, shape, thr):
        """3-D uint8 mask of ``shape`` whose voxel (0, 0, 0) has packed key ``key0``: 1 at the
        voxels above ``thr`` of the first ``blocks`` blocks (those outside it left out)."""
        mask = wp.zeros(tuple(int(v) for v in shape), dtype=wp.uint8, device=self.dev)
        step = 64 if str(self.dev).startswith("cpu") else 1
        if int(blocks):
            self.launch(_pool_mask, (int(blocks), 512 // step),
                        [self.values, self.keys, *(int(v) for v in key0), float(thr), step, mask], self.dev)
        return mask

    def write(self, values: np.ndarray) -> None:
        v = np.full(self.values.shape[0], UNKNOWN, np.float32)
        v[: values.size] = values
        self.values.assign(wp.array(v, dtype=wp.float32, device=self.dev))
