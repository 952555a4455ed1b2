"""Warp scan insertion: one thread per ray walks OctoMap's DDA and marks voxels in a flag
volume spanning the scan; occupied end voxels are marked after, so they win. The float set-up
is done on the host (``_numpy.ray_setup``); the kernel only adds, compares and steps."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp

wp = import_warp()


@wp.kernel
def _walk(ke: wp.array2d(dtype=wp.int32), step: wp.array2d(dtype=wp.int32), tmax: wp.array2d(dtype=wp.float64),
          tdelta: wp.array2d(dtype=wp.float64), length: wp.array(dtype=wp.float64), flags: wp.array3d(dtype=wp.uint8),
          k0: int, k1: int, k2: int, b0: int, b1: int, b2: int):
    r = wp.tid()
    c0 = k0
    c1 = k1
    c2 = k2
    t0 = tmax[r, 0]
    t1 = tmax[r, 1]
    t2 = tmax[r, 2]
    flags[c0 - b0, c1 - b1, c2 - b2] = wp.uint8(1)
    done = bool(False)
    while not done:
        dim = int(2)
        if t0 < t1:
            if t0 < t2:
                dim = 0
        elif t1 < t2:
            dim = 1
        if dim == 0:
            c0 = c0 + step[r, 0]
            t0 = t0 + tdelta[r, 0]
        elif dim == 1:
            c1 = c1 + step[r, 1]
            t1 = t1 + tdelta[r, 1]
        else:
            c2 = c2 + step[r, 2]
            t2 = t2 + tdelta[r, 2]
        if c0 == ke[r, 0] and c1 == ke[r, 1] and c2 == ke[r, 2]:
            done = True
        elif wp.min(wp.min(t0, t1), t2) > length[r]:
            done = True
        else:
            flags[c0 - b0, c1 - b1, c2 - b2] = wp.uint8(1)


@wp.kernel
def _mark(keys: wp.array2d(dtype=wp.int32), flags: wp.array3d(dtype=wp.uint8), b0: int, b1: int, b2: int):
    i = wp.tid()
    flags[keys[i, 0] - b0, keys[i, 1] - b1, keys[i, 2] - b2] = wp.uint8(2)


def flag_scan(rt, setup, occupied_keys, lo, shape) -> np.ndarray:
    ko, ke, step, tmax, tdelta, length = setup
    dev = rt.device
    flags = wp.zeros(tuple(int(v) for v in shape), dtype=wp.uint8, device=dev)
    b = [int(v) for v in lo]
    n = ke.shape[0]
    if n:
        arr = lambda a, dt: wp.array(np.ascontiguousarray(a), dtype=dt, device=dev)  # noqa: E731
        wp.launch(_walk, dim=n, device=dev,
                  inputs=[arr(ke.astype(np.int32), wp.int32), arr(step, wp.int32), arr(tmax, wp.float64),
                          arr(tdelta, wp.float64), arr(length, wp.float64), flags, int(ko[0]), int(ko[1]), int(ko[2]), *b])
    if occupied_keys.shape[0]:
        wp.launch(_mark, dim=occupied_keys.shape[0], device=dev,
                  inputs=[wp.array(occupied_keys.astype(np.int32), dtype=wp.int32, device=dev), flags, *b])
    return flags.numpy()
