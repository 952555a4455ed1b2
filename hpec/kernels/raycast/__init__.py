"""Ray casting of scans into voxel keys with OctoMap's exact arithmetic.

:func:`scan_update` gives a scan's (free, occupied) packed keys on any backend. numpy walks all
rays in lock-step; Taichi and Warp give each ray a thread that marks a flag volume spanning the
scan (occupied marked last), from a float set-up computed once on the host, so all three take
OctoMap's decisions exactly.
"""

from __future__ import annotations

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module
from hpec.kernels.raycast._numpy import (
    TREE_MAX, coord_to_key, discretize, key_to_coord, pack, ray_keys, ray_setup, scan_ends, unpack,
)
from hpec.kernels.raycast._numpy import scan_update as _scan_update_numpy
from hpec.kernels.raycast.cost import insertion_cost, ray_steps

__all__ = ["TREE_MAX", "coord_to_key", "discretize", "key_to_coord", "pack", "unpack", "ray_keys", "scan_update",
           "insertion_cost", "ray_steps", "MAX_FLAG_CELLS"]

MAX_FLAG_CELLS = 2**31  # the flag volume over a scan's bounding box, one byte a voxel


def scan_update(points: np.ndarray, origin: np.ndarray, res: float, max_range: float = -1.0, *,
                backend: str = "numpy", device: str = "cpu") -> tuple[np.ndarray, np.ndarray]:
    """(free, occupied) sorted unique packed keys of one scan (finite float points (N, 3))."""
    rt = backends.get_runtime(backend, device)
    if rt.backend == "numpy":
        return _scan_update_numpy(points, origin, res, max_range)
    p = np.asarray(points, np.float32).reshape(-1, 3)
    o = np.asarray(origin, np.float32)
    ends, near = scan_ends(p, o, max_range)
    setup = ray_setup(o, ends, res)
    ko, ke = setup[0], setup[1]
    k, ok = coord_to_key(p[near], res)
    occ = k[ok]
    allk = np.concatenate([ko[None], ke, occ])
    lo, hi = allk.min(axis=0), allk.max(axis=0)
    shape = hi - lo + 1
    cells = int(np.prod(shape.astype(np.int64)))
    if cells > MAX_FLAG_CELLS:
        raise ValueError(f"the scan spans {shape.tolist()} voxels ({cells} cells), over the flag volume's "
                         f"{MAX_FLAG_CELLS}: give a max_range or a coarser resolution")
    flags = backend_module(__name__, rt.backend).flag_scan(rt, setup, occ, lo, shape)
    idx = np.argwhere(flags == 1) + lo
    free = pack(idx)
    occupied = pack(np.argwhere(flags == 2) + lo)
    return free, occupied
