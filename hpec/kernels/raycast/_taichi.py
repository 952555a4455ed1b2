"""Taichi scan insertion: one thread per ray walks OctoMap's DDA and marks voxels in a flag
volume spanning the scan; occupied end voxels are marked after, so they win. The float set-up
is done on the host (``_numpy.ray_setup``); the kernel only adds, compares and steps, so it
takes OctoMap's decisions exactly."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels.raycast import _numpy as ref

ti = import_taichi()


@ti.kernel
def _walk(ke: ti.types.ndarray(dtype=ti.i32, ndim=2), step: ti.types.ndarray(dtype=ti.i32, ndim=2),
          tmax: ti.types.ndarray(dtype=ti.f64, ndim=2), tdelta: ti.types.ndarray(dtype=ti.f64, ndim=2),
          length: ti.types.ndarray(dtype=ti.f64, ndim=1), flags: ti.types.ndarray(dtype=ti.u8, ndim=3),
          k0: ti.i32, k1: ti.i32, k2: ti.i32, b0: ti.i32, b1: ti.i32, b2: ti.i32):
    for r in range(ke.shape[0]):
        c0, c1, c2 = k0, k1, k2
        t0, t1, t2 = tmax[r, 0], tmax[r, 1], tmax[r, 2]
        flags[c0 - b0, c1 - b1, c2 - b2] = ti.u8(1)
        done = False
        while not done:
            dim = 2
            if t0 < t1:
                if t0 < t2:
                    dim = 0
            elif t1 < t2:
                dim = 1
            if dim == 0:
                c0 += step[r, 0]
                t0 += tdelta[r, 0]
            elif dim == 1:
                c1 += step[r, 1]
                t1 += tdelta[r, 1]
            else:
                c2 += step[r, 2]
                t2 += tdelta[r, 2]
            if c0 == ke[r, 0] and c1 == ke[r, 1] and c2 == ke[r, 2]:
                done = True
            elif ti.min(ti.min(t0, t1), t2) > length[r]:
                done = True
            else:
                flags[c0 - b0, c1 - b1, c2 - b2] = ti.u8(1)


@ti.kernel
def _mark(keys: ti.types.ndarray(dtype=ti.i32, ndim=2), flags: ti.types.ndarray(dtype=ti.u8, ndim=3),
          b0: ti.i32, b1: ti.i32, b2: ti.i32):
    for i in range(keys.shape[0]):
        flags[keys[i, 0] - b0, keys[i, 1] - b1, keys[i, 2] - b2] = ti.u8(2)


def _nd(a, dtype):
    t = ti.ndarray(dtype, shape=a.shape)
    t.from_numpy(np.ascontiguousarray(a))
    return t


def flag_scan(rt, setup, occupied_keys, lo, shape) -> np.ndarray:
    ko, ke, step, tmax, tdelta, length = setup
    flags = ti.ndarray(ti.u8, shape=tuple(int(v) for v in shape))
    flags.from_numpy(np.zeros(flags.shape, np.uint8))
    b = [int(v) for v in lo]
    if ke.shape[0]:
        _walk(_nd(ke.astype(np.int32), ti.i32), _nd(step, ti.i32), _nd(tmax, ti.f64), _nd(tdelta, ti.f64),
              _nd(length, ti.f64), flags, int(ko[0]), int(ko[1]), int(ko[2]), *b)
    if occupied_keys.shape[0]:
        _mark(_nd(occupied_keys.astype(np.int32), ti.i32), flags, *b)
    return flags.to_numpy()
