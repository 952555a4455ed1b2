"""numpy reference of OctoMap's scan insertion (``OcTree::insertPointCloud`` with
``lazy_eval=False``), reproducing its arithmetic: points are float32 (OctoMap's point3d),
keys ``floor(coord / res) + 32768`` in double, the ray walk of ``computeRayKeys`` (3D DDA by
Amanatides & Woo in double with float32 direction and length), ``computeUpdate``'s max-range
rule and the occupied-over-free preference.

Keys are packed into one int64 each (``k0 << 32 | k1 << 16 | k2``) for set operations.
"""

from __future__ import annotations

import math

import numpy as np

TREE_MAX = 32768  # OctoMap's tree_max_val for depth 16


def pack(keys: np.ndarray) -> np.ndarray:
    k = keys.astype(np.int64)
    return (k[..., 0] << 32) | (k[..., 1] << 16) | k[..., 2]


def unpack(codes: np.ndarray) -> np.ndarray:
    c = np.asarray(codes, np.int64)
    return np.stack([(c >> 32) & 0xFFFF, (c >> 16) & 0xFFFF, c & 0xFFFF], axis=-1)


def coord_to_key(coords: np.ndarray, res: float) -> tuple[np.ndarray, np.ndarray]:
    """OctoMap's ``coordToKeyChecked``: (keys (..., 3) int64, inside-the-tree mask)."""
    k = np.floor((1.0 / res) * np.asarray(coords, np.float32).astype(np.float64)).astype(np.int64) + TREE_MAX
    return k, np.all((k >= 0) & (k < 2 * TREE_MAX), axis=-1)


def scalar_key(c: float, inv_res: float) -> int | None:
    """:func:`coord_to_key` of one coordinate (a float32 value, as a Python float) in scalar
    Python, for a scan's set-up: the key, None outside the tree."""
    k = math.floor(inv_res * c) + TREE_MAX
    return k if 0 <= k < 2 * TREE_MAX else None


def key_to_coord(keys: np.ndarray, res: float) -> np.ndarray:
    """Voxel centres (double) of keys, as ``keyToCoord``."""
    return ((np.asarray(keys, np.int64) - TREE_MAX).astype(np.float64) + 0.5) * res


def _norm(v: np.ndarray) -> np.ndarray:
    """point3d::norm(): the squared sum in float32, its square root in double."""
    v = v.astype(np.float32)
    ns = (v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1]) + v[:, 2] * v[:, 2]
    return np.sqrt(ns.astype(np.float64))


def ray_keys(origin: np.ndarray, ends: np.ndarray, res: float, with_rays: bool = False):
    """Packed keys of the voxels ``computeRayKeys(origin, end)`` returns for every end:
    the origin's voxel and each voxel crossed up to, not including, the end's; nothing for a
    ray that starts and ends in one voxel or leaves the tree. Duplicates are kept.

    With ``with_rays`` also the index (into ``ends``) of the ray each key came from."""
    ko, ke, step, tmax, tdelta, length, walked = ray_setup(origin, ends, res, with_rays=True)
    n = ke.shape[0]
    out = [np.repeat(pack(ko[None])[0], n)]
    ids = [np.arange(n)]
    cur = np.repeat(ko[None], n, axis=0)
    active = np.arange(n)
    while active.size:
        tm = tmax[active]
        dim = np.where(tm[:, 0] < tm[:, 1], np.where(tm[:, 0] < tm[:, 2], 0, 2), np.where(tm[:, 1] < tm[:, 2], 1, 2))
        cur[active, dim] += step[active, dim]
        tmax[active, dim] += tdelta[active, dim]
        c = cur[active]
        reached = np.all(c == ke[active], axis=1)
        past = tmax[active].min(axis=1) > length[active]
        keep = ~reached & ~past
        out.append(pack(c[keep]))
        active = active[keep]
        ids.append(active)
    keys = np.concatenate(out)
    return (keys, walked[np.concatenate(ids)]) if with_rays else keys


BIG_T = 1e300  # tMax of an axis the ray does not move along (OctoMap: DBL_MAX; never chosen either way)


def ray_setup(origin: np.ndarray, ends: np.ndarray, res: float, with_rays: bool = False):
    """The float32/double set-up of ``computeRayKeys`` for every ray, done once on the host so
    that the device kernels only add, compare and step (no rounding they could do differently).

    Returns (ko (3,), ke (n, 3), step (n, 3) int32, tmax (n, 3), tdelta (n, 3), length (n,)),
    for the rays that leave their first voxel and end inside the tree (others add nothing);
    with ``with_rays`` also those rays' indices into ``ends``.
    """
    o = np.asarray(origin, np.float32)
    e = np.asarray(ends, np.float32).reshape(-1, 3)
    ko, ok_o = coord_to_key(o, res)
    if not ok_o:
        raise ValueError(f"origin {o.tolist()} lies outside OctoMap's key range at resolution {res}")
    ke, ok_e = coord_to_key(e, res)
    sel = ok_e & ~np.all(ke == ko, axis=1)
    e, ke = e[sel], ke[sel]
    d = (e - o).astype(np.float32)
    length = _norm(d).astype(np.float32)
    d = d / length[:, None]
    step = np.sign(d).astype(np.int32)
    d64 = d.astype(np.float64)
    border = key_to_coord(ko, res)[None, :] + (step * res * 0.5).astype(np.float32).astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        tmax = np.where(step != 0, (border - o.astype(np.float64)[None, :]) / d64, BIG_T)
        tdelta = np.where(step != 0, res / np.abs(d64), 0.0)
    out = ko, ke, step, tmax, tdelta, length.astype(np.float64)
    return out + (np.flatnonzero(sel),) if with_rays else out


def scan_ends(points: np.ndarray, origin: np.ndarray, max_range: float):
    """(ray ends (n, 3) float32, near mask): ``computeUpdate``'s rule for points past max_range."""
    p = np.asarray(points, np.float32).reshape(-1, 3)
    o = np.asarray(origin, np.float32)
    near = np.ones(p.shape[0], bool) if max_range < 0 else _norm(p - o) <= max_range
    ends = p.copy()
    if (~near).any():
        far = p[~near] - o
        ends[~near] = o + (far / _norm(far).astype(np.float32)[:, None]) * np.float32(max_range)
    return ends, near


COUNTS = ("outside", "beyond_max_range", "clipped_points", "clipped_rays")


def scan_update(points: np.ndarray, origin: np.ndarray, res: float, max_range: float = -1.0, window=None):
    """(free, occupied, counts) of one scan, as ``computeUpdate``: a point within ``max_range``
    (or any point when it is < 0) frees its ray and occupies its voxel; a farther one frees the
    ray cut at ``max_range`` and occupies nothing; voxels both free and occupied are occupied.

    free and occupied are sorted unique packed keys. ``window`` (lo (3,), shape (3,)) keeps only
    the keys inside that box of keys (a bounded grid). ``counts`` (int64, see :data:`COUNTS`):
    points outside OctoMap's key range, points beyond max_range, points whose voxel lies outside
    the window, and rays that visited a voxel outside it.
    """
    p = np.asarray(points, np.float32).reshape(-1, 3)
    o = np.asarray(origin, np.float32)
    ends, near = scan_ends(p, o, max_range)
    kp, inside = coord_to_key(p, res)
    counts = np.array([(~inside).sum(), (~near).sum(), 0, 0], np.int64)
    keys, rays = ray_keys(o, ends, res, with_rays=True)
    occ = kp[near & inside]
    if window is not None:
        lo, shape = (np.asarray(v, np.int64) for v in window)
        kk = unpack(keys)
        keep = np.all((kk >= lo) & (kk < lo + shape), axis=1)
        counts[3] = np.unique(rays[~keep]).size
        keys = keys[keep]
        keep = np.all((occ >= lo) & (occ < lo + shape), axis=1)
        counts[2] = (~keep).sum()
        occ = occ[keep]
    free = np.unique(keys)
    occupied = np.unique(pack(occ))
    free = np.setdiff1d(free, occupied, assume_unique=True)
    return free, occupied, counts


def scan_constants(origin: np.ndarray, res: float, max_range: float) -> dict:
    """The ray-invariant part of ``computeRayKeys``'s set-up, computed once on the host as the
    reference does, for the device kernels (which then do each ray's set-up themselves).

    Every float32 operation a kernel does is done in double and rounded to float32 after each
    operation: for +, -, *, / and sqrt that gives the correctly rounded float32 result (double
    has more than 2 x 24 + 2 bits), and products of float32 values are exact in double, so a
    compiler's fused multiply-adds change nothing. The border offsets ``(centre +- res/2) - o``
    are formed here, so a kernel's double arithmetic is one division per axis and adds.
    """
    # scalar Python arithmetic (double, as coord_to_key and key_to_coord's numpy): a scan's set-up
    # sits in front of its first kernel, ~25 us of numpy calls for three numbers
    o = np.asarray(origin, np.float32).reshape(3).tolist()
    inv = 1.0 / res
    ko = [scalar_key(v, inv) for v in o]
    if None in ko:
        raise ValueError(f"origin {o} lies outside OctoMap's key range at resolution {res}")
    kc = [((k - TREE_MAX) + 0.5) * res for k in ko]
    half = float(np.float32(res * 0.5))
    return {"o": o, "ko": ko, "num_plus": [(c + half) - v for c, v in zip(kc, o)],
            "num_minus": [(c - half) - v for c, v in zip(kc, o)], "res": float(res), "inv_res": float(inv),
            "max_range": float(max_range), "max_range32": float(np.float32(max_range))}


def discretize(points: np.ndarray, res: float) -> np.ndarray:
    """``computeDiscreteUpdate``'s end points: one per voxel hit, at the voxel's centre (float32)."""
    k, ok = coord_to_key(points, res)
    codes = np.unique(pack(k[ok]))
    return key_to_coord(unpack(codes), res).astype(np.float32)
