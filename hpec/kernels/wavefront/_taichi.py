"""Taichi wavefront: parallel Bellman-Ford relaxation (Jacobi sweeps), the planner's cost grid
built from the map's device masks, and the path walked down the field by one thread."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels import _taichi_host as host
from hpec.kernels.wavefront import WALL, WALL_BELOW, sweep_box

ti = import_taichi()

_f64_3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
_f64_1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
_i32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
_i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
_u8_1 = ti.types.ndarray(dtype=ti.u8, ndim=1)


@ti.func
def _best(c: ti.template(), d: ti.template(), x, y, z):
    """[the least d[u] + w(u, v) over v = (x, y, z)'s finite neighbours u, its offset index 0..25
    (26: none)] as a float64 pair."""
    nx, ny, nz = c.shape[0], c.shape[1], c.shape[2]
    cv = c[x, y, z]
    best = ti.f64(WALL)
    at = 26
    for n in ti.static(range(26)):
        o = n + (1 if n >= 13 else 0)  # skip (0, 0, 0)
        i, j, k = o // 9 - 1, (o // 3) % 3 - 1, o % 3 - 1
        xx, yy, zz = x + i, y + j, z + k
        if 0 <= xx < nx and 0 <= yy < ny and 0 <= zz < nz:
            cu = c[xx, yy, zz]
            du = d[xx, yy, zz]
            if cu < ti.f64(WALL_BELOW) and du < ti.f64(WALL_BELOW):
                ln = ti.sqrt(ti.cast(i * i + j * j + k * k, ti.f64))
                cand = du + ln * ((cu + cv) / ti.f64(2.0))
                if cand < best:
                    best = cand
                    at = n
    return ti.Vector([best, ti.cast(at, ti.f64)], dt=ti.f64)


@ti.kernel
def _seed(d: _f64_3, gx: ti.i32, gy: ti.i32, gz: ti.i32):
    for x, y, z in d:
        d[x, y, z] = ti.f64(0.0) if (x == gx and y == gy and z == gz) else ti.f64(WALL)


@ti.kernel
def _relax(c: _f64_3, src: _f64_3, dst: _f64_3, track: ti.i32, chk: _f64_1, sx: ti.i32, sy: ti.i32, sz: ti.i32,
           gx: ti.i32, gy: ti.i32, gz: ti.i32, x0: ti.i32, y0: ti.i32, z0: ti.i32, x1: ti.i32, y1: ti.i32, z1: ti.i32,
           k: ti.i32):
    """Sweep ``k`` over the cells within ``k`` of the goal; launched over a box [x0, x1) x ... that
    holds them (a chunk's last sweep's), the cells outside sweep k's own box left alone."""
    for x, y, z in ti.ndrange((x0, x1), (y0, y1), (z0, z1)):
        if ti.abs(x - gx) <= k and ti.abs(y - gy) <= k and ti.abs(z - gz) <= k:
            old = src[x, y, z]
            best = old
            if c[x, y, z] < ti.f64(WALL_BELOW):
                best = ti.min(best, _best(c, src, x, y, z)[0])
            dst[x, y, z] = best
            if track != 0:  # the sweep a check reads: the least value it changed, and the start's
                if best < old and best < chk[0]:
                    ti.atomic_min(chk[0], best)
                if x == sx and y == sy and z == sz:
                    chk[1] = best


@ti.kernel
def _mask_costs(known: _u8_1, wall: _u8_1, mx: ti.i32, my: ti.i32, mz: ti.i32, ox: ti.i32, oy: ti.i32, oz: ti.i32,
                unknown_cost: ti.f64, c: _f64_3):
    for x, y, z in c:
        v = unknown_cost
        qx, qy, qz = x - ox, y - oy, z - oz
        if 0 <= qx < mx and 0 <= qy < my and 0 <= qz < mz:
            q = (qx * my + qy) * mz + qz
            if wall[q] != 0:
                v = ti.f64(WALL)
            elif known[q] != 0:
                v = ti.f64(1.0)
        c[x, y, z] = v


@ti.kernel
def _ends(c: _f64_3, sx: ti.i32, sy: ti.i32, sz: ti.i32, gx: ti.i32, gy: ti.i32, gz: ti.i32, out: _f64_1):
    out[0] = c[sx, sy, sz]
    out[1] = c[gx, gy, gz]


@ti.kernel
def _descend(c: _f64_3, d: _f64_3, sx: ti.i32, sy: ti.i32, sz: ti.i32, gx: ti.i32, gy: ti.i32, gz: ti.i32,
             path: _i32_2, out: _i32_1):
    ti.loop_config(serialize=True)
    for _ in range(1):
        x, y, z = sx, sy, sz
        path[0, 0], path[0, 1], path[0, 2] = x, y, z
        n, status = 1, 0
        while status == 0 and (x != gx or y != gy or z != gz):
            if n >= path.shape[0]:
                status = 2
            else:
                b = _best(c, d, x, y, z)
                at = ti.cast(b[1], ti.i32)
                if at == 26 or b[0] > d[x, y, z]:
                    status = 1
                else:
                    o = at + (1 if at >= 13 else 0)
                    nx, ny, nz = x + o // 9 - 1, y + (o // 3) % 3 - 1, z + o % 3 - 1
                    if d[nx, ny, nz] >= d[x, y, z]:
                        status = 1
                    else:
                        x, y, z = nx, ny, nz
                        path[n, 0], path[n, 1], path[n, 2] = x, y, z
                        n += 1
        out[0], out[1] = n, status


def mask_costs(rt, known, wall, mask_shape, offset, shape, unknown_cost: float):
    """The planner's cost grid (float64, ``WALL`` for walls) of ``shape`` on the device, from two
    flat uint8 device masks of ``mask_shape`` placed at ``offset`` in it; cells outside them cost
    ``unknown_cost``."""
    c = ti.ndarray(ti.f64, shape=tuple(int(v) for v in shape))
    _mask_costs(known, wall, *(int(v) for v in mask_shape), *(int(v) for v in offset), float(unknown_cost), c)
    return c


def upload_costs(rt, c: np.ndarray):
    C = ti.ndarray(ti.f64, shape=c.shape)
    C.from_numpy(np.where(np.isfinite(c), c, WALL))
    return C


def seeded(rt, shape, goal):
    """A field of ``shape``: 0 at the goal, WALL (unreached) elsewhere."""
    d = ti.ndarray(ti.f64, shape=tuple(shape))
    _seed(d, *goal)
    return d


def check_pair(rt):
    return ti.ndarray(ti.f64, shape=2)


def reset_pair(chk) -> None:
    chk.fill(WALL)


# where the sweeps run as compute graphs by default: where tests/slam/test_plan.py
# (test_taichi_sweep_graph: graph against plain launches, bit for bit) has passed: x64 (the VM)
# and CUDA (an H100, 2026-12-22: the EuRoC pipeline's plan stage 9.8 / 9.2 -> 6.7 / 6.4 ms)
GRAPH_CHECKED = (ti.x64, ti.arm64, ti.cuda)


def _sweep_graph(count: int, first: int):
    """A Taichi compute graph of ``count`` sweeps, the first reading buffer ``b<first>``, each the
    next's source, the last tracked: one ``run`` launches them from C++ (Taichi's Python sets a
    launch's 18 arguments itself otherwise, ~0.1 ms a sweep on an H100's host). One a (count,
    first buffer, Taichi program)."""
    def build():
        A, K = ti.graph.Arg, ti.graph.ArgKind
        nd = {n: A(K.NDARRAY, n, ti.f64, ndim=3) for n in ("c", "b0", "b1")}
        chk = A(K.NDARRAY, "chk", ti.f64, ndim=1)
        sc = {n: A(K.SCALAR, n, ti.i32) for n in ("off", "on", "sx", "sy", "sz", "gx", "gy", "gz",
                                                   "x0", "y0", "z0", "x1", "y1", "z1")}
        ks = [A(K.SCALAR, f"k{j}", ti.i32) for j in range(count)]
        builder = ti.graph.GraphBuilder()
        for j in range(count):
            src = (first + j) % 2
            builder.dispatch(_relax, nd["c"], nd[f"b{src}"], nd[f"b{1 - src}"], sc["on" if j == count - 1 else "off"],
                             chk, *(sc[n] for n in ("sx", "sy", "sz", "gx", "gy", "gz", "x0", "y0", "z0", "x1", "y1",
                                                    "z1")), ks[j])
        return builder.compile()

    return host.compiled_graph(("sweeps", count, first), build)


class Sweeper:
    """The sweeps of one field from ``goal`` on buffers ``a`` (latest) and ``b``: a chunk of them
    over its last sweep's box (:func:`hpec.kernels.wavefront.sweep_box`; each sweep's cells
    outside its own box left alone, so the same cells written as sweep by sweep), as one compute
    graph (:func:`_sweep_graph`) where it has been checked (:data:`GRAPH_CHECKED`), else one
    launch a sweep."""

    def __init__(self, rt, C, a, b, chk, start, goal, graph=None):
        self.C, self.bufs, self.latest, self.chk = C, (a, b), 0, chk
        self.start, self.goal = tuple(int(v) for v in start), tuple(int(v) for v in goal)
        self.graph = host.arch_in(GRAPH_CHECKED) if graph is None else bool(graph)
        self.args = {"c": C, "b0": a, "b1": b, "chk": chk, "off": 0, "on": 1,
                     **dict(zip(("sx", "sy", "sz"), self.start)), **dict(zip(("gx", "gy", "gz"), self.goal))}

    @property
    def a(self):
        return self.bufs[self.latest]

    def run(self, k0: int, count: int) -> None:
        """Sweeps ``k0 + 1 .. k0 + count``, the last tracked for the check."""
        lo, dim = sweep_box(self.C.shape, self.goal, k0 + count)
        hi = tuple(int(a + n) for a, n in zip(lo, dim))
        if self.graph:
            args = dict(self.args, **dict(zip(("x0", "y0", "z0"), lo)), **dict(zip(("x1", "y1", "z1"), hi)))
            args.update((f"k{j}", k0 + j + 1) for j in range(count))
            _sweep_graph(count, self.latest).run(args)
            self.latest = (self.latest + count) % 2
            return
        for j in range(count):
            src = self.bufs[self.latest]
            _relax(self.C, src, self.bufs[1 - self.latest], int(j == count - 1), self.chk, *self.start, *self.goal,
                   *lo, *hi, k0 + j + 1)
            self.latest ^= 1


def ends(rt, C, start, goal) -> np.ndarray:
    """The costs of the start and goal cells, on the host."""
    out = ti.ndarray(ti.f64, shape=2)
    _ends(C, *start, *goal, out)
    return out.to_numpy()


def descend(rt, C, d, start, goal, rows: int):
    """(path cells (n, 3) int32 from start to goal down the field ``d``, status: 0 reached,
    1 stuck, 2 longer than ``rows``)."""
    path = ti.ndarray(ti.i32, shape=(rows, 3))
    out = ti.ndarray(ti.i32, shape=2)
    _descend(C, d, *start, *goal, path, out)
    n, status = (int(v) for v in out.to_numpy())
    return path.to_numpy()[:n], status
