"""Warp wavefront: parallel Bellman-Ford relaxation (Jacobi sweeps), the planner's cost grid built
from the map's device masks, and the path walked down the field by one thread."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels._warp_launch import Relauncher
from hpec.kernels.wavefront import WALL, WALL_BELOW, sweep_box

wp = import_warp()


@wp.func
def _best(c: wp.array3d(dtype=wp.float64), d: wp.array3d(dtype=wp.float64), x: int, y: int, z: int):
    """(the least d[u] + w(u, v) over v = (x, y, z)'s finite neighbours u, its offset index 0..25; 26: none)."""
    nx = c.shape[0]
    ny = c.shape[1]
    nz = c.shape[2]
    cv = c[x, y, z]
    best = wp.float64(WALL)
    at = int(26)
    n = int(0)
    for i in range(-1, 2):
        for j in range(-1, 2):
            for k in range(-1, 2):
                if i != 0 or j != 0 or k != 0:
                    xx = x + i
                    yy = y + j
                    zz = z + k
                    if xx >= 0 and xx < nx and yy >= 0 and yy < ny and zz >= 0 and zz < nz:
                        cu = c[xx, yy, zz]
                        du = d[xx, yy, zz]
                        if cu < wp.float64(WALL_BELOW) and du < wp.float64(WALL_BELOW):
                            ln = wp.sqrt(wp.float64(i * i + j * j + k * k))
                            cand = du + ln * ((cu + cv) / wp.float64(2.0))
                            if cand < best:
                                best = cand
                                at = n
                    n = n + 1
    return best, at


@wp.kernel
def _relax(c: wp.array3d(dtype=wp.float64), src: wp.array3d(dtype=wp.float64), dst: wp.array3d(dtype=wp.float64),
           track: int, chk: wp.array(dtype=wp.float64), sx: int, sy: int, sz: int, gx: int, gy: int, gz: int,
           x0: int, y0: int, z0: int, k: int):
    """Sweep ``k`` over the cells within ``k`` of the goal; launched over a box at (x0, y0, z0)
    that holds them (a chunk's last sweep's), the threads outside sweep k's own box idle."""
    i, j, l = wp.tid()
    x = x0 + i
    y = y0 + j
    z = z0 + l
    if wp.abs(x - gx) > k or wp.abs(y - gy) > k or wp.abs(z - gz) > k:
        return
    old = src[x, y, z]
    best = old
    if c[x, y, z] < wp.float64(WALL_BELOW):
        cand, n = _best(c, src, x, y, z)
        if cand < best:
            best = cand
    dst[x, y, z] = best
    if track != 0:  # the sweep a check reads: the least value it changed, and the start's
        if best < old and best < chk[0]:
            wp.atomic_min(chk, 0, best)
        if x == sx and y == sy and z == sz:
            chk[1] = best


@wp.kernel
def _seed(d: wp.array3d(dtype=wp.float64), gx: int, gy: int, gz: int):
    x, y, z = wp.tid()
    v = wp.float64(WALL)
    if x == gx and y == gy and z == gz:
        v = wp.float64(0.0)
    d[x, y, z] = v


@wp.kernel
def _mask_costs(known: wp.array3d(dtype=wp.uint8), wall: wp.array3d(dtype=wp.uint8), ox: int, oy: int, oz: int,
                unknown_cost: wp.float64, c: wp.array3d(dtype=wp.float64)):
    x, y, z = wp.tid()
    v = unknown_cost
    qx = x - ox
    qy = y - oy
    qz = z - oz
    if qx >= 0 and qx < known.shape[0] and qy >= 0 and qy < known.shape[1] and qz >= 0 and qz < known.shape[2]:
        if wall[qx, qy, qz] != wp.uint8(0):
            v = wp.float64(WALL)
        elif known[qx, qy, qz] != wp.uint8(0):
            v = wp.float64(1.0)
    c[x, y, z] = v


@wp.kernel
def _ends(c: wp.array3d(dtype=wp.float64), sx: int, sy: int, sz: int, gx: int, gy: int, gz: int,
          out: wp.array(dtype=wp.float64)):
    out[0] = c[sx, sy, sz]
    out[1] = c[gx, gy, gz]


@wp.kernel
def _descend(c: wp.array3d(dtype=wp.float64), d: wp.array3d(dtype=wp.float64), sx: int, sy: int, sz: int,
             gx: int, gy: int, gz: int, path: wp.array2d(dtype=wp.int32), out: wp.array(dtype=wp.int32)):
    x = sx
    y = sy
    z = sz
    path[0, 0] = x
    path[0, 1] = y
    path[0, 2] = z
    n = int(1)
    status = int(0)
    while status == 0 and (x != gx or y != gy or z != gz):
        if n >= path.shape[0]:
            status = 2
        else:
            cand, at = _best(c, d, x, y, z)
            if at == 26 or cand > d[x, y, z]:
                status = 1
            else:
                o = at + wp.where(at >= 13, 1, 0)  # skip (0, 0, 0)
                nx = x + o // 9 - 1
                ny = y + (o // 3) % 3 - 1
                nz = z + o % 3 - 1
                if d[nx, ny, nz] >= d[x, y, z]:
                    status = 1
                else:
                    x = nx
                    y = ny
                    z = nz
                    path[n, 0] = x
                    path[n, 1] = y
                    path[n, 2] = z
                    n = n + 1
    out[0] = n
    out[1] = status


# the planner's one-off launches (a plan every few frames), recorded once and relaunched with the
# arguments that changed; the commands keep the last plan's arrays alive until the next
_rec = Relauncher()


def mask_costs(rt, known, wall, mask_shape, offset, shape, unknown_cost: float):
    """The planner's cost grid (float64, ``WALL`` for walls) of ``shape`` on the device, from two
    3-D uint8 device masks placed at ``offset`` in it; cells outside them cost ``unknown_cost``."""
    c = wp.empty(tuple(int(v) for v in shape), dtype=wp.float64, device=rt.device)
    _rec.launch(_mask_costs, c.shape, [known, wall, *(int(v) for v in offset), float(unknown_cost), c], rt.device)
    return c


def upload_costs(rt, c: np.ndarray):
    return wp.array(np.where(np.isfinite(c), c, WALL), dtype=wp.float64, device=rt.device)


def seeded(rt, shape, goal):
    """A field of ``shape``: 0 at the goal, WALL (unreached) elsewhere."""
    d = wp.empty(shape, dtype=wp.float64, device=rt.device)
    _rec.launch(_seed, shape, [d, *(int(v) for v in goal)], rt.device)
    return d


def check_pair(rt):
    return wp.empty(2, dtype=wp.float64, device=rt.device)


def reset_pair(chk) -> None:
    chk.fill_(WALL)


class Sweeper:
    """The sweeps of one field from ``goal`` on buffers ``a`` (latest) and ``b``, by recorded
    launches: one ``wp.launch(record_cmd=True)`` for each (source buffer, tracked) pair, then a
    sweep sets its number and relaunches (a full ``wp.launch`` packs its 15 arguments each time:
    tens of microseconds, most of a sweep's cost on a GPU). A chunk of sweeps runs over its last
    sweep's box, each sweep's threads outside its own box idle: the same cells written."""

    _ARGS = [a.label for a in _relax.adj.args]
    _K, _X0 = _ARGS.index("k"), _ARGS.index("x0")  # the arguments a relaunch sets (x0, y0, z0 in a row)

    def __init__(self, rt, C, a, b, chk, start, goal):
        self.rt, self.C, self.bufs, self.latest = rt, C, (a, b), 0
        self.chk, self.start, self.goal = chk, tuple(start), tuple(goal)
        self.cmds = {}  # (source buffer, tracked) -> [recorded launch, the box it is set to]

    @property
    def a(self):
        return self.bufs[self.latest]

    def run(self, k0: int, count: int) -> None:
        """Sweeps ``k0 + 1 .. k0 + count``, the last tracked for the check."""
        box = sweep_box(self.C.shape, self.goal, k0 + count)
        for j in range(count):
            entry = self._cmd(self.latest, j == count - 1)
            cmd = entry[0]
            if entry[1] != box:
                lo, dim = box
                cmd.set_dim(dim)
                for i, v in enumerate(lo):
                    cmd.set_param_at_index_from_ctype(self._X0 + i, int(v))
                entry[1] = box
            cmd.set_param_at_index_from_ctype(self._K, int(k0 + j + 1))
            cmd.launch()
            self.latest ^= 1

    def _cmd(self, src: int, track: bool) -> list:
        key = (src, track)
        if key not in self.cmds:
            cmd = wp.launch(_relax, dim=(1, 1, 1), device=self.rt.device, record_cmd=True,
                            inputs=[self.C, self.bufs[src], self.bufs[1 - src], int(track), self.chk,
                                    *self.start, *self.goal, 0, 0, 0, 0])
            self.cmds[key] = [cmd, None]
        return self.cmds[key]


def ends(rt, C, start, goal) -> np.ndarray:
    """The costs of the start and goal cells, on the host."""
    out = wp.empty(2, dtype=wp.float64, device=rt.device)
    _rec.launch(_ends, 1, [C, *(int(v) for v in start), *(int(v) for v in goal), out], rt.device)
    return out.numpy()


def descend(rt, C, d, start, goal, rows: int):
    """(path cells (n, 3) int32 from start to goal down the field ``d``, status: 0 reached,
    1 stuck, 2 longer than ``rows``)."""
    dev = rt.device
    path = wp.empty((rows, 3), dtype=wp.int32, device=dev)
    out = wp.empty(2, dtype=wp.int32, device=dev)
    _rec.launch(_descend, 1, [C, d, *(int(v) for v in start), *(int(v) for v in goal), path, out], dev)
    n, status = (int(v) for v in out.numpy())
    return path.numpy()[:n], status
