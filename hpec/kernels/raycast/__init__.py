"""Ray casting of scans into voxel keys with OctoMap's exact arithmetic.

:func:`scan_update` gives a scan's (free, occupied) packed keys on any backend (for the
host-merged map of numpy); :class:`BlockMap` keeps 8^3-voxel blocks of float32 log-odds on a
Taichi / Warp device, allocated on first touch (the unbounded map); :class:`BoxMap` keeps a
box of float32 log-odds on a backend's device and inserts scans into it there (the bounded,
dense grid). numpy walks all rays in lock-step;
Taichi and Warp give each point a thread that does OctoMap's set-up and DDA itself and stamps
the voxels of a box free, a second kernel stamps the end voxels occupied (so occupied beats
free), then the stamped voxels get the scan's one update, so all three take OctoMap's
decisions exactly and deterministically.
"""

from __future__ import annotations

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module
from hpec.kernels._checks import finite_rows
from hpec.kernels.raycast._numpy import (
    COUNTS, TREE_MAX, coord_to_key, discretize, key_to_coord, pack, ray_keys, scalar_key, scan_constants, scan_ends,
    unpack,
)
from hpec.kernels.raycast._numpy import scan_update as _scan_update_numpy
from hpec.kernels.raycast.cost import insertion_cost, ray_steps

__all__ = ["TREE_MAX", "COUNTS", "coord_to_key", "discretize", "key_to_coord", "pack", "unpack", "ray_keys",
           "scan_update", "BoxMap", "BlockMap", "insertion_cost", "ray_steps", "MAX_BOX_CELLS"]

MAX_BOX_CELLS = 2**31 - 1  # voxels of a box (int32 indices on the devices)
UNKNOWN_BELOW = -1.0e29  # the devices' log-odds of an unknown voxel (-1e30) lies below this
BOUND_CHUNKS = 1024  # device points' bounding box: a thread per chunk of consecutive points, the host reduces


def bound_chunks(n: int) -> tuple[int, int]:
    """(chunks, points a chunk) for the bounding box of ``n`` device points: at most
    BOUND_CHUNKS chunks, at least one (an empty array gives one empty chunk)."""
    chunks = max(1, min(BOUND_CHUNKS, n))
    return chunks, -(-n // chunks) if n else 1


def reduce_bounds(b: np.ndarray, finite: np.ndarray):
    """(min (3,), max (3,), finite count) from the per-chunk rows (chunks, 6) and counts."""
    return b[:, :3].min(axis=0), b[:, 3:].max(axis=0), int(finite.sum())


COUNT_SLOTS = 64  # each of the devices' 7 counters spread over this many slots (atomics kept off one address)


def sum_slots(counts: np.ndarray) -> np.ndarray:
    """The 7 counters (int64) of a device counts array, (7 * COUNT_SLOTS,) slots, on the host."""
    return np.asarray(counts).reshape(7, COUNT_SLOTS).sum(axis=1).astype(np.int64)


# the most voxels (1 B of stamp each) a "range" scan window may take: 64 Mi, origin +- 10 m at 5 cm
RANGE_WINDOW_CELLS = 2**26

# The block map's index on the device: OctoMap's 2^16 keys a axis are KEY_BLOCKS blocks of 8,
# grouped in pages of INDEX_PAGE^3 blocks (16 KiB of int32 pool slots, -1 none; 128 voxels a
# side), offset by half a page so that the key space's centre (the world origin, where most maps
# start) lies mid-page, not on a corner of eight; a top box of int32 page numbers (-1 none, -2
# wanted by the scan being inserted) over the pages the scans' windows have covered, grown by
# the host before a scan that leaves it (the host knows each window). The kernels allocate pages
# and blocks with atomic counters, so a scan's insertion never waits for the host. Its int32
# state (INDEX_STATE entries): blocks, pages, the scan's (block, slot) pairs, blocks refused
# (pool full), pages refused, the scan's window check.
KEY_BLOCKS = 65536 // 8
INDEX_PAGE = 16
INDEX_SHIFT = INDEX_PAGE // 2  # added to a block key before paging
INDEX_STATE = 8
APPLY_THREADS = 2**18  # threads of a GPU's update of the touched blocks (each steps through the voxels)


def index_page(bkeys) -> tuple[np.ndarray, np.ndarray]:
    """(page coordinates, coordinates in the page) of block keys (..., 3), as the kernels page them."""
    k = np.asarray(bkeys, np.int64) + INDEX_SHIFT
    return k // INDEX_PAGE, k % INDEX_PAGE


def window_pages(blo, nb) -> tuple[np.ndarray, np.ndarray]:
    """(first page (3,), pages a axis (3,)) of the index pages holding a window's blocks in
    OctoMap's key space (``nb`` a axis from block key ``blo``)."""
    lo = index_page(np.clip(blo, 0, KEY_BLOCKS - 1))[0]
    return lo, index_page(np.clip(np.asarray(blo) + nb - 1, 0, KEY_BLOCKS - 1))[0] - lo + 1


def grown_box(lo, shape, plo, pn, margin: int = 1):
    """(lo, shape) int64 of a top box grown to hold pages ``plo .. plo + pn - 1`` as well as its
    own (an empty box, shape 0, holds none), ``margin`` pages more on every side; None if it
    holds them already."""
    plo, phi = np.asarray(plo, np.int64), np.asarray(plo, np.int64) + np.asarray(pn, np.int64)
    lo, shape = np.asarray(lo, np.int64), np.asarray(shape, np.int64)
    if np.prod(shape) > 0:
        if np.all(plo >= lo) and np.all(phi <= lo + shape):
            return None
        plo, phi = np.minimum(plo, lo), np.maximum(phi, lo + shape)
    return plo - margin, phi - plo + 2 * margin


class TopBox:
    """A pool's top box of page numbers (``top``, a backend's array; its entry 0's page
    ``top_lo`` and its ``top_shape``), as both backends' pools keep it; each gives
    ``_top_regrid``, the new box's array with the old entries copied in on the device."""

    top_lo = top_shape = (0, 0, 0)  # an empty box until the first cover

    def top_args(self) -> tuple:
        """The kernels' view of the top box: its entry 0's page (3) and its last two dimensions."""
        return (*self.top_lo, self.top_shape[1], self.top_shape[2])

    def cover(self, plo, pn) -> None:
        """Grow the top box (on the device, entries kept) to hold pages ``plo .. plo + pn - 1``."""
        got = grown_box(self.top_lo, self.top_shape, plo, pn)
        if got is None:
            return
        lo, shape = (tuple(int(v) for v in a) for a in got)
        offset = [a - b for a, b in zip(self.top_lo, lo)] if np.prod(self.top_shape) else None
        self.top, self.top_lo, self.top_shape = self._top_regrid(shape, offset), lo, shape


def index_bytes(top_cells: int, page_capacity: int) -> int:
    """Device bytes of a block map's index: a top box of ``top_cells`` entries, room for
    ``page_capacity`` pages, the state."""
    return 4 * int(top_cells) + 4 * INDEX_PAGE**3 * int(page_capacity) + 4 * INDEX_STATE


def _check_cells(shape, what: str) -> int:
    cells = int(np.prod(np.asarray(shape, np.int64)))
    if cells > MAX_BOX_CELLS:
        raise ValueError(f"{what} spans {np.asarray(shape).tolist()} voxels ({cells} cells), over the "
                         f"{MAX_BOX_CELLS} a box may hold: give a max_range, smaller bounds or a coarser resolution")
    return cells


def _volume_bytes(shape, with_values: bool) -> int:
    """Bytes a backend's Volume keeps between scans: 1 B of stamp a voxel, 1 B of block flag a
    256 voxels (the backends' BLOCK), 4 B of log-odds a voxel for a map (the per-scan end-voxel
    indices, 4 B a point, not counted)."""
    cells = int(np.prod(np.asarray(shape, np.int64)))
    return cells * (5 if with_values else 1) + -(-cells // 256)


def _box_keys(flat: np.ndarray, lo, shape) -> np.ndarray:
    """Packed keys (sorted when ``flat`` is) of row-major indices into a box of keys."""
    n1, n2 = int(shape[1]), int(shape[2])
    f = np.asarray(flat, np.int64)
    i0, rem = np.divmod(f, n1 * n2)
    i1, i2 = np.divmod(rem, n2)
    return ((i0 + int(lo[0])) << 32) | ((i1 + int(lo[1])) << 16) | (i2 + int(lo[2]))


def _scan_window(p, origin, res: float, max_range: float, extent=None):
    """(lo, shape) of a box of keys holding every voxel a scan of finite float32 points ``p``
    can touch: from the points' bounding box with the origin (cut to origin +- max_range), two
    voxels of margin for float32 rounding and DDA ties. Falls back to the end points' keys when
    the box leaves OctoMap's key range (a point outside it is dropped, not traced). ``extent``
    (min, max) gives the bounding box instead, and ``p`` may then be a callable giving the
    points only if the fallback needs them."""
    o = np.asarray(origin, np.float32)
    if extent is None:
        extent = (np.array([p[:, i].min() for i in range(3)], np.float32),
                  np.array([p[:, i].max() for i in range(3)], np.float32))
    mn = np.minimum(np.asarray(extent[0], np.float32), o)
    mx = np.maximum(np.asarray(extent[1], np.float32), o)
    if max_range >= 0:
        mn, mx = np.maximum(mn, o - np.float32(max_range)), np.minimum(mx, o + np.float32(max_range))
    klo, ok_lo = coord_to_key(mn, res)
    khi, ok_hi = coord_to_key(mx, res)
    if not (ok_lo and ok_hi):
        ends, _ = scan_ends(p() if callable(p) else p, o, max_range)
        k, ok = coord_to_key(ends, res)
        allk = np.concatenate([coord_to_key(o, res)[0][None], k[ok]])
        klo, khi = allk.min(axis=0), allk.max(axis=0)
    lo = klo - 2
    return lo, khi + 3 - lo


def _range_window(c: dict, res: float):
    """(lo, shape) int64 (3,) of :func:`_scan_window` for the box origin +- max_range (float32
    arithmetic, as there) from a scan's :func:`scan_constants` ``c`` in scalar Python (a GPU
    scan's set-up waits on it); None where the box leaves OctoMap's key range."""
    r = c["max_range32"]
    inv = 1.0 / res
    lo, hi = [], []
    for v in c["o"]:
        klo, khi = scalar_key(float(np.float32(v - r)), inv), scalar_key(float(np.float32(v + r)), inv)
        if klo is None or khi is None:
            return None
        lo.append(klo - 2)
        hi.append(khi + 3)
    lo = np.array(lo, np.int64)
    return lo, np.array(hi, np.int64) - lo


def scan_update(points: np.ndarray, origin: np.ndarray, res: float, max_range: float = -1.0, *,
                backend: str = "numpy", device: str = "cpu"):
    """(free, occupied, counts) of one scan of finite points (N, 3): sorted unique packed keys
    and the counts of :data:`COUNTS` (see ``_numpy.scan_update``)."""
    rt = backends.get_runtime(backend, device)
    if rt.backend == "numpy":
        return _scan_update_numpy(points, origin, res, max_range)
    p = np.ascontiguousarray(np.asarray(points, np.float32).reshape(-1, 3))
    c = scan_constants(origin, res, max_range)
    lo, shape = _scan_window(p, origin, res, max_range)
    _check_cells(shape, "the scan")
    vol = backend_module(__name__, rt.backend).Volume(rt, shape, with_values=False)
    vol.mark(vol.points(p), c, lo)
    counts = vol.read_counts()[:4]
    if counts[2] or counts[3]:
        raise RuntimeError(f"{counts[3]} rays and {counts[2]} points left their scan's window {lo.tolist()} + "
                           f"{shape.tolist()}: a bug in the window's bounds")
    st = vol.read_stamps()
    return _box_keys(np.flatnonzero(st == 1), lo, shape), _box_keys(np.flatnonzero(st == 2), lo, shape), counts


class BoxMap:
    """float32 log-odds of the box of voxel keys ``lo .. lo + shape - 1`` on one backend and
    device (numpy: a host array; Taichi / Warp: device arrays, 4 B of log-odds and 1 B of
    stamp a voxel, 1 B of flag a 256 voxels). :meth:`insert` applies one scan with OctoMap's semantics, voxels outside
    the box clipped and counted."""

    def __init__(self, lo, shape, *, backend: str = "numpy", device: str = "cpu"):
        self.rt = backends.get_runtime(backend, device)
        self.lo = np.asarray(lo, np.int64).reshape(3)
        self.shape = np.asarray(shape, np.int64).reshape(3)
        if np.any(self.shape < 1):
            raise ValueError(f"a box needs at least one voxel along each axis, got shape {self.shape.tolist()}")
        self.cells = _check_cells(self.shape, "the box")
        if self.rt.backend == "numpy":
            self._values = np.full(self.cells, np.nan, np.float32)
        else:
            self._vol = backend_module(__name__, self.rt.backend).Volume(self.rt, self.shape, with_values=True)

    def memory_bytes(self) -> int:
        return self.cells * 4 if self.rt.backend == "numpy" else _volume_bytes(self.shape, True)

    def upload(self, points: np.ndarray):
        """Finite float32 points (N, 3) in the form :meth:`insert` takes them on this device."""
        p = np.ascontiguousarray(np.asarray(points, np.float32).reshape(-1, 3))
        return p if self.rt.backend == "numpy" else self._vol.points(p)

    def device_points(self, points):
        """``points`` if it is this backend's device array (Warp array, Taichi ndarray) of
        float32 (N, 3) points on this map's device, None if it is something else (a host
        array); TypeError / ValueError for a device array of the wrong kind or device."""
        return None if self.rt.backend == "numpy" else self._vol.own(points)

    def insert(self, points, origin, res: float, max_range: float, sensor, report: bool = True):
        """Insert one scan (``points`` from :meth:`upload` or :meth:`device_points`). Returns the
        int64 counts of :data:`COUNTS` + (free, occupied) voxels updated + the non-finite points
        the kernel skipped (device arrays are not checked on the host), or None with
        ``report=False`` (then nothing waits for the device)."""
        c = scan_constants(origin, res, max_range)  # checks the origin first
        hit, miss = sensor.hit, sensor.miss
        cmin, cmax = sensor.clamp
        if self.rt.backend == "numpy":
            free, occ, counts = _scan_update_numpy(points, origin, res, max_range, window=(self.lo, self.shape))
            for codes, delta in ((free, miss), (occ, hit)):
                idx = np.ravel_multi_index(tuple((unpack(codes) - self.lo).T), tuple(self.shape))
                v = self._values[idx]
                self._values[idx] = np.clip(np.where(np.isnan(v), np.float32(0), v) + delta, cmin, cmax)
            return np.concatenate([counts, [free.size, occ.size, 0]]).astype(np.int64)
        self._vol.mark(points, c, self.lo)
        self._vol.apply(hit, miss, cmin, cmax)
        return self._vol.read_counts() if report else None

    def cast_ray(self, o32: np.ndarray, d32: np.ndarray, res: float, threshold, max_range: float,
                 ignore_unknown: bool):
        """``OccupancyGrid.cast_ray`` on the device (Taichi / Warp): a thread a ray through the
        box's log-odds, the numpy walk's arithmetic; voxels outside the box are unknown."""
        if self.rt.backend == "numpy":
            raise ValueError("the numpy box map casts rays through the host view")
        o32 = np.ascontiguousarray(o32, np.float32)
        d32 = np.ascontiguousarray(d32, np.float32)
        if o32.shape[0] == 0:
            return np.zeros(0, bool), np.zeros((0, 3), np.float32)
        return self._vol.cast(o32, d32, self.lo, res, np.float32(threshold), max_range, ignore_unknown)

    def occupied_mask(self, threshold, pad: int):
        """(key of the mask's voxel (0, 0, 0), shape, mask on the device) of the occupied voxels
        (log-odds above ``threshold``) in their bounding box grown by ``pad`` voxels (which may
        reach past the box: free there), or None when none is occupied. Taichi / Warp only; the
        mask is a flat uint8 ``ti.ndarray`` or a 3-D uint8 ``wp.array``."""
        if self.rt.backend == "numpy":
            raise ValueError("the numpy box map builds its mask on the host")
        bb = self._vol.occupied_bbox(np.float32(threshold))
        if bb[3] < 0:
            return None
        start = bb[:3] - pad
        shape = bb[3:] - start + pad + 1
        return self.lo + start, shape, self._vol.occupied_mask(start, shape, np.float32(threshold))

    def known_mask(self, pad: int = 0):
        """As :meth:`occupied_mask` for the known voxels (any log-odds)."""
        return self.occupied_mask(np.float32(UNKNOWN_BELOW), pad)

    def mask_at(self, key0, shape, threshold):
        """Device mask (as :meth:`occupied_mask` gives) of the voxels above ``threshold`` in the
        sub-box of ``shape`` voxels whose voxel (0, 0, 0) has key ``key0`` (free past the box)."""
        if self.rt.backend == "numpy":
            raise ValueError("the numpy box map builds its mask on the host")
        return self._vol.occupied_mask(np.asarray(key0, np.int64) - self.lo, shape, np.float32(threshold))

    def values(self) -> np.ndarray:
        """Host copy of the log-odds (cells,), row-major over the box, NaN where unknown."""
        if self.rt.backend == "numpy":
            return self._values.copy()
        v = self._vol.read_values()
        v[v < -1.0e29] = np.nan
        return v

    def contents(self) -> tuple[np.ndarray, np.ndarray]:
        """(sorted packed keys, log-odds) of the known voxels."""
        v = self.values()
        idx = np.flatnonzero(~np.isnan(v))
        return _box_keys(idx, self.lo, self.shape), v[idx]

    def set_contents(self, keys: np.ndarray, values: np.ndarray) -> None:
        """Replace the map by these voxels (packed keys inside the box) and log-odds."""
        k = unpack(keys) - self.lo
        if k.size and (np.any(k < 0) or np.any(k >= self.shape)):
            raise ValueError("a voxel lies outside the box")
        v = np.full(self.cells, np.nan, np.float32)
        v[np.ravel_multi_index(tuple(k.T), tuple(self.shape))] = values
        if self.rt.backend == "numpy":
            self._values = v
        else:
            self._vol.write_values(np.where(np.isnan(v), np.float32(-1.0e30), v))


_LOCAL = np.stack(np.meshgrid(np.arange(8), np.arange(8), np.arange(8), indexing="ij"), axis=-1).reshape(512, 3)


class BlockMap:
    """Block-sparse float32 log-odds on a Taichi / Warp device, growing without bound: blocks of
    8^3 voxels (x-major), allocated on first touch in a pool of device memory that doubles when
    full, found through a two-level index on the device (see :data:`INDEX_PAGE`: block key =
    voxel key // 8 -> page (a top box) -> pool slot).

    :meth:`insert` marks a scan into a window box of stamps around it (the dense map's kernels,
    so OctoMap's decisions are the same), finds the window's touched blocks, allocates the
    missing index pages and pool blocks and applies the updates into the pool, all on the
    device, then reads the counts back once (on a GPU the host never waits mid-scan). Where the
    pool or the index is full the refused blocks are counted, the host grows the arrays and the
    allocation and update run again for those blocks. The window (uint8 stamps, block flags) is
    kept and reused while the scans fit in it."""

    EDGE = 8

    def __init__(self, *, backend: str, device: str = "cpu", blocks: int = 1024, window: str | None = None):
        self.rt = backends.get_runtime(backend, device)
        if self.rt.backend == "numpy":
            raise ValueError("the block-sparse map runs on Taichi or Warp; numpy's unbounded map is the host-merged one")
        if window not in (None, "points", "range"):
            raise ValueError(f"window must be None, 'points' or 'range', got {window!r}")
        self.window = window or self.default_window(self.rt.is_cuda)
        self._mod = backend_module(__name__, self.rt.backend)
        self._pool = self._mod.Pool(self.rt, blocks)
        self._n = 0  # blocks allocated: the index's count, read back with each scan
        self._win = None

    @staticmethod
    def default_window(cuda: bool) -> str:
        """The scan window (see :meth:`insert`): "points" their bounding box, "range" origin +-
        max_range where there is one; "range" on a GPU, "points" elsewhere."""
        return "range" if cuda else "points"

    @staticmethod
    def window_for(window: str, res: float, max_range: float) -> str:
        """The window a scan at ``res`` with ``max_range`` is marked into by a map of ``window``:
        "range" (origin +- max_range) where that is "range", there is a max_range and that box
        holds at most :data:`RANGE_WINDOW_CELLS` voxels; "points" (their bounding box) otherwise."""
        fits = 0 <= max_range and (2 * max_range / res + 5) ** 3 <= RANGE_WINDOW_CELLS
        return "range" if window == "range" and fits else "points"

    @property
    def blocks(self) -> int:
        return self._n

    def memory_bytes(self) -> int:
        """The pool as allocated (2048 B of log-odds and 12 B of key a block), the device index
        (its top box, 16 KiB a page) and the window."""
        pool = self._pool
        return pool.capacity * 2060 + index_bytes(int(np.prod(pool.top_shape)), pool.page_capacity) + self.scratch_bytes()

    def scratch_bytes(self) -> int:
        """The scan window's stamps and block flags (kept between scans; on a GPU, with a
        max_range, the whole origin +- max_range box: 13.8 MB at 5 cm and 5.6 m)."""
        return 0 if self._win is None else _volume_bytes(self._win.shape, False)

    def device_points(self, points):
        """As :meth:`BoxMap.device_points`."""
        return self._mod.own_points(self.rt.device, points)

    def upload(self, points: np.ndarray):
        """A device array (Taichi ndarray / Warp array, on the CPU too) of float32 points (N, 3)."""
        return self._mod.upload_points(self.rt.device, points)

    def insert(self, points, origin, res: float, max_range: float, sensor) -> np.ndarray:
        """Insert one scan: finite host points (N, 3), or a device array (from :meth:`upload` or
        :meth:`device_points`; its non-finite rows skipped and counted by the kernel, its
        bounding box found on the device). The int64 counts of :meth:`BoxMap.insert`. The scan
        is marked into a window of stamps around it: the points' bounding box cut to origin +-
        max_range, or with ``window`` "range" (a GPU's default) and a max_range the whole origin
        +- max_range (no bounds read back) where that holds at most :data:`RANGE_WINDOW_CELLS`
        voxels; either holds every voxel the scan touches, so the updates are the same."""
        c = scan_constants(origin, res, max_range)
        on_device = self.device_points(points) is not None
        p = points if on_device else np.ascontiguousarray(np.asarray(points, np.float32).reshape(-1, 3))
        ranged = self.window_for(self.window, res, max_range) == "range"
        got = ranged and _range_window(c, res)
        if got:
            # the scan's reach: on a GPU reading the points' bounds back costs more than the
            # larger window's block scan (the same updates: any window holding the scan's
            # voxels gives them); a longer reach takes the points' box rather than that much scratch
            wlo, wshape = got
        elif ranged:  # the reach leaves the key space
            o32, r32 = np.asarray(origin, np.float32), np.float32(max_range)
            host = (lambda: finite_rows(backends.to_host(p))[0]) if on_device else p
            wlo, wshape = _scan_window(host, origin, res, max_range, extent=(o32 - r32, o32 + r32))
        elif on_device:
            mn, mx, finite = self._mod.points_bounds(p)
            if finite == 0:
                return np.array([0] * 6 + [p.shape[0]], np.int64)
            wlo, wshape = _scan_window(lambda: finite_rows(backends.to_host(p))[0], origin, res, max_range,
                                       extent=(mn, mx))
        else:
            wlo, wshape = _scan_window(p, origin, res, max_range)
        e = self.EDGE  # the window in whole blocks, in Python ints (the first kernel waits on this)
        lo = [(int(v) // e) * e for v in wlo]
        shape = [-(-(int(a) + int(n) - b) // e) * e for a, n, b in zip(wlo, wshape, lo)]
        if shape[0] * shape[1] * shape[2] > MAX_BOX_CELLS:
            _check_cells(shape, "the scan's window")
        if self._win is None or any(a > b for a, b in zip(shape, self._win.shape)):
            grown = shape if self._win is None else np.maximum(shape, self._win.shape)
            self._win = None  # the old window's memory first
            self._win = self._mod.Volume(self.rt, grown, with_values=False)
        win = self._win
        shape = list(win.shape)
        win.mark(p if on_device else win.points(p), c, lo)
        nb, blo = [v // e for v in shape], [v // e for v in lo]
        pages = window_pages(blo, nb)
        self._pool.cover(*pages)  # the top box holds the window's pages before a kernel looks there
        win.touched_blocks(nb, blo, self._pool)
        while True:
            # one read: the counts for the report and the window check (a clipped ray only drops
            # marks; where it failed the device allocated and applied nothing) and the index state
            counts, state = win.update_pool(nb, blo, pages, self._pool, sensor.hit, sensor.miss, *sensor.clamp)
            if counts[2] or counts[3]:
                self._win = None  # its stamps not applied: the map is as before the scan
                raise RuntimeError(f"{counts[3]} rays and {counts[2]} points left their scan's window "
                                   f"{lo} + {shape}: a bug in the window's bounds")
            if not (state[3] or state[4]):
                break
            self._grow(state)
        self._n = int(state[0])
        return counts

    def _grow(self, state) -> None:
        """Room for the blocks and pages a scan's allocation refused (state 3 and 4: the pool
        and the index at least doubled), the counters set back to what was handed out."""
        pool = self._pool
        cap, pcap = pool.capacity, pool.page_capacity
        if state[3]:
            pool.grow(max(2 * cap, cap + int(state[3])))
        if state[4]:
            pool.grow_pages(max(2 * pcap, pcap + int(state[4])))
        pool.set_state([min(int(state[0]), cap), min(int(state[1]), pcap)] + [0] * (INDEX_STATE - 2))

    def _bases(self) -> np.ndarray:
        """(blocks, 3) int64 packed-key coordinates of each pool slot's voxel (0, 0, 0)."""
        return self._pool.read_keys(self.blocks) * self.EDGE

    def occupied_mask(self, threshold, pad: int):
        """As :meth:`BoxMap.occupied_mask`, built on the device from the pool: the box of its
        voxels above ``threshold`` (six numbers read back), then those voxels scattered into a
        zeroed mask by each block's key; the pool itself is never copied to the host."""
        thr = np.float32(threshold)
        got = self._pool.box_above(self.blocks, thr)
        if got is None:
            return None
        start = got[0] - pad
        shape = got[1] - start + pad + 1
        _check_cells(shape, "the occupied voxels' box")
        return start, shape, self._pool.mask(self.blocks, start, shape, thr)

    def known_mask(self, pad: int = 0):
        """As :meth:`occupied_mask` for the known voxels (any log-odds)."""
        return self.occupied_mask(np.float32(UNKNOWN_BELOW), pad)

    def mask_at(self, key0, shape, threshold):
        """As :meth:`BoxMap.mask_at` (packed-key ``key0``), for a sub-box that holds every voxel
        above ``threshold`` (as the known voxels' box holds the occupied ones); ValueError if
        one lies outside it."""
        key0, shape = np.asarray(key0, np.int64), np.asarray(shape, np.int64)
        thr = np.float32(threshold)
        got = self._pool.box_above(self.blocks, thr)
        if got is not None and (np.any(got[0] < key0) or np.any(got[1] >= key0 + shape)):
            raise ValueError(f"voxels above {float(thr)} lie outside the sub-box {key0.tolist()} + {shape.tolist()}")
        return self._pool.mask(self.blocks if got is not None else 0, key0, shape, thr)

    def contents(self) -> tuple[np.ndarray, np.ndarray]:
        """(sorted packed keys, log-odds) of the known voxels."""
        n = self.blocks
        if not n:
            return np.empty(0, np.int64), np.empty(0, np.float32)
        v = self._pool.read(n).reshape(n, 512)
        base = self._bases()
        known = v > np.float32(-1.0e29)
        slot, local = np.nonzero(known)
        keys = pack(base[slot] + _LOCAL[local])
        order = np.argsort(keys)
        return keys[order], v[slot, local][order]

    def set_contents(self, keys: np.ndarray, values: np.ndarray) -> None:
        """Replace the map by these voxels (packed keys) and log-odds: pool slots in block-key
        order, the index built on the host."""
        k = unpack(np.asarray(keys, np.int64))
        ub, inv = np.unique(pack(k // self.EDGE), return_inverse=True)
        n = ub.size
        bk = unpack(ub)
        page, in_page = index_page(bk)
        pk, pinv = np.unique(pack(page), return_inverse=True)
        pu = unpack(pk)
        tlo = pu.min(axis=0) if pk.size else np.zeros(3, np.int64)
        tshape = pu.max(axis=0) - tlo + 1 if pk.size else np.ones(3, np.int64)
        top = np.full(int(np.prod(tshape)), -1, np.int32)
        top[np.ravel_multi_index(tuple((pu - tlo).T), tuple(tshape))] = np.arange(pk.size)
        pages = np.full(max(1, pk.size) * INDEX_PAGE**3, -1, np.int32)
        pages[pinv * INDEX_PAGE**3 + np.ravel_multi_index(tuple(in_page.T), (INDEX_PAGE,) * 3)] = np.arange(n)
        self._pool = self._mod.Pool(self.rt, max(1024, n), pages=max(1, pk.size))
        local = ((k % self.EDGE) * np.array([64, 8, 1])).sum(axis=1)
        v = np.full(max(1, n) * 512, np.float32(-1.0e30), np.float32)
        v[inv * 512 + local] = np.asarray(values, np.float32)
        self._pool.write(v)
        self._pool.write_index(bk, top, tlo, tshape, pages, [n, pk.size] + [0] * (INDEX_STATE - 2))
        self._n = n
