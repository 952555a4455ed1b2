"""Warp wavefront: parallel Bellman-Ford relaxation until no cell changes."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp

wp = import_warp()


@wp.kernel
def _relax(c: wp.array3d(dtype=wp.float64), src: wp.array3d(dtype=wp.float64), dst: wp.array3d(dtype=wp.float64),
           changed: wp.array(dtype=wp.int32)):
    x, y, z = wp.tid()
    nx = c.shape[0]
    ny = c.shape[1]
    nz = c.shape[2]
    best = src[x, y, z]
    cv = c[x, y, z]
    if cv < wp.float64(1e300):
        for i in range(-1, 2):
            for j in range(-1, 2):
                for k in range(-1, 2):
                    if i != 0 or j != 0 or k != 0:
                        xx = x + i
                        yy = y + j
                        zz = z + k
                        if xx >= 0 and xx < nx and yy >= 0 and yy < ny and zz >= 0 and zz < nz:
                            cu = c[xx, yy, zz]
                            du = src[xx, yy, zz]
                            if cu < wp.float64(1e300) and du < wp.float64(1e300):
                                ln = wp.sqrt(wp.float64(i * i + j * j + k * k))
                                cand = du + ln * ((cu + cv) / wp.float64(2.0))
                                if cand < best:
                                    best = cand
    dst[x, y, z] = best
    if best < src[x, y, z]:
        changed[0] = 1


def cost_to_go(rt, c: np.ndarray, goal) -> np.ndarray:
    d = rt.device
    cc = np.where(np.isfinite(c), c, 1e301)
    d0 = np.full(c.shape, 1e301)
    d0[goal] = 0.0
    C = wp.array(cc, dtype=wp.float64, device=d)
    a = wp.array(d0, dtype=wp.float64, device=d)
    b = wp.zeros(c.shape, dtype=wp.float64, device=d)
    flag = wp.zeros(1, dtype=wp.int32, device=d)
    while True:
        flag.zero_()
        wp.launch(_relax, dim=c.shape, inputs=[C, a, b, flag], device=d)
        a, b = b, a
        if int(flag.numpy()[0]) == 0:
            break
    out = a.numpy()
    return np.where(out > 1e300, np.inf, out)
