"""Taichi EDT: Felzenszwalb-Huttenlocher along each axis, a thread per line."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels import _taichi_host as host
from hpec.kernels.edt import INF

ti = import_taichi()

_i64_1 = ti.types.ndarray(dtype=ti.i64, ndim=1)
_i32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
_u8_1 = ti.types.ndarray(dtype=ti.u8, ndim=1)
_f64_1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
_f64_2 = ti.types.ndarray(dtype=ti.f64, ndim=2)

# Scratch buffers (flat, reused while big enough): allocating and zeroing ~60 MB of them a call
# cost more than the three passes on a 160 x 120 x 90 grid (18 ms of ~95 on the 2-core VM).
_SCRATCH: dict = {}


def _scratch(name: str, dtype, size: int):
    buf = _SCRATCH.get(name)
    if buf is None or buf.shape[0] < size:
        cap = max(size, int(1.25 * buf.shape[0]) if buf is not None else 0)
        buf = _SCRATCH[name] = ti.ndarray(dtype, shape=cap)
    return buf


@ti.func
def _idx(axis: ti.template(), q, i0, i1, ny, nz):
    """Flat row-major index of element q of the line (i0, i1) along ``axis``."""
    q_, a, b = ti.cast(q, ti.i64), ti.cast(i0, ti.i64), ti.cast(i1, ti.i64)
    ny_, nz_ = ti.cast(ny, ti.i64), ti.cast(nz, ti.i64)
    r = (q_ * ny_ + a) * nz_ + b
    if ti.static(axis == 1):
        r = (a * ny_ + q_) * nz_ + b
    elif ti.static(axis == 2):
        r = (a * ny_ + b) * nz_ + q_
    return r


@ti.func
def _f(src: ti.template(), mask: ti.template(), first: ti.template(), r, inf):
    """The pass's input at flat index r: from the occupancy mask on the first pass."""
    v = inf
    if ti.static(first):
        if mask[r] != 0:
            v = 0
    else:
        v = src[r]
    return v


def _named_kernel(name: str):
    """``ti.kernel`` of a function renamed ``name`` (the kernels made a pass each below)."""
    def wrap(fn):
        fn.__name__ = fn.__qualname__ = name
        return ti.kernel(fn)
    return wrap


def _make_pass(axis: int, first: bool):
    """The pass along ``axis`` as a kernel of its own (``axis`` and ``first`` compile-time
    constants, not template arguments, which Taichi's compute graphs cannot take)."""
    @_named_kernel(f"_pass_{axis}{'_first' if first else ''}")
    def kernel(src: _i64_1, mask: _u8_1, dst: _i64_1, v: _i32_1, z: _f64_1, nx: ti.i32, ny: ti.i32, nz: ti.i32,
               inf: ti.i64):
        """1-D squared EDT of every line along ``axis`` into ``dst``; the input is ``src`` or, on
        the first pass, 0 at the mask's voxels and ``inf`` elsewhere. v, z: n and n + 1 a line."""
        n, a, b = nx, ny * nz, nz  # line length, lines, the second index's extent
        if ti.static(axis == 1):
            n, a, b = ny, nx * nz, nz
        elif ti.static(axis == 2):
            n, a, b = nz, nx * ny, ny
        for line in range(a):
            i0 = line // b
            i1 = line % b
            vb = ti.cast(line, ti.i64) * n
            zb = ti.cast(line, ti.i64) * (n + 1)
            k = 0
            found = 0
            for q in range(n):
                fq = _f(src, mask, first, _idx(axis, q, i0, i1, ny, nz), inf)
                if fq < inf:
                    if found == 0:
                        v[vb] = q
                        z[zb] = ti.f64(-1e30)
                        z[zb + 1] = ti.f64(1e30)
                        found = 1
                        k = 0
                    else:
                        s = ti.cast(0.0, ti.f64)
                        while True:
                            r = v[vb + k]
                            fr = _f(src, mask, first, _idx(axis, r, i0, i1, ny, nz), inf)
                            s = (ti.cast(fq + q * q, ti.f64) - ti.cast(fr + r * r, ti.f64)) / (2.0 * (q - r))
                            if s <= z[zb + k] and k > 0:
                                k -= 1
                            else:
                                break
                        if s <= z[zb + k]:  # k == 0 and the new parabola hides the first one everywhere
                            v[vb] = q
                            z[zb] = ti.f64(-1e30)
                            z[zb + 1] = ti.f64(1e30)
                        else:
                            k += 1
                            v[vb + k] = q
                            z[zb + k] = s
                            z[zb + k + 1] = ti.f64(1e30)
            k = 0
            for q in range(n):
                o = _idx(axis, q, i0, i1, ny, nz)
                if found == 0:
                    dst[o] = inf
                else:
                    while z[zb + k + 1] < q:
                        k += 1
                    r = v[vb + k]
                    fr = _f(src, mask, first, _idx(axis, r, i0, i1, ny, nz), inf)
                    dst[o] = ti.cast((q - r) * (q - r), ti.i64) + fr

    return kernel


_PASSES = [_make_pass(0, True), _make_pass(1, False), _make_pass(2, False)]


@ti.func
def _dist(sq: ti.template(), i, j, k, ny, nz, res: ti.f64):
    return ti.sqrt(ti.cast(sq[(ti.cast(i, ti.i64) * ny + j) * ti.cast(nz, ti.i64) + k], ti.f64)) * res


@ti.kernel
def _rows(sq: _i64_1, nx: ti.i32, ny: ti.i32, nz: ti.i32, res: ti.f64, rows: _f64_2):
    for i, j, k in ti.ndrange(nx, ny, nz):
        r = (ti.cast(i, ti.i64) * ny + j) * ti.cast(nz, ti.i64) + k
        rows[r, 0] = _dist(sq, i, j, k, ny, nz, res)
        # numpy.gradient: central differences inside, one-sided on the faces
        for a in ti.static(range(3)):
            n = nx
            if ti.static(a == 1):
                n = ny
            elif ti.static(a == 2):
                n = nz
            q = ti.Vector([i, j, k])[a]
            lo, hi = ti.max(q - 1, 0), ti.min(q + 1, n - 1)
            ia, ib = ti.Vector([i, j, k]), ti.Vector([i, j, k])
            ia[a], ib[a] = hi, lo
            diff = _dist(sq, ia[0], ia[1], ia[2], ny, nz, res) - _dist(sq, ib[0], ib[1], ib[2], ny, nz, res)
            g = diff / res
            if hi - lo == 2:
                g = diff / (2.0 * res)
            rows[r, 1 + a] = g


def field_rows(rt, m: np.ndarray, res: float, radius=None):
    sq = _squared_distance(rt, m, radius)
    rows = ti.ndarray(ti.f64, shape=(m.size, 4))
    _rows(sq, *m.shape, res, rows)
    return rows


def squared_distance(rt, m: np.ndarray, radius=None) -> np.ndarray:
    return _squared_distance(rt, m, radius).to_numpy()[: m.size].reshape(m.shape)


def field_rows_mask(rt, mask, shape, res: float, radius=None, out=None):
    """field_rows of a flat uint8 ``ti.ndarray`` mask of ``shape`` already on the device, into
    ``out`` (:func:`new_rows`) or a new buffer."""
    shape = tuple(int(v) for v in shape)
    sq = _sq_from_mask(mask, shape) if radius is None else _truncated(mask, shape, radius)
    rows = new_rows(rt, int(np.prod(shape))) if out is None else out
    _rows(sq, *shape, res, rows)
    return rows


def new_rows(rt, n: int):
    return ti.ndarray(ti.f64, shape=(n, 4))


def rows_fit(rt, rows, n: int) -> bool:
    return (isinstance(rows, ti.lang._ndarray.Ndarray) and rows.dtype == ti.f64 and len(rows.shape) == 2
            and rows.shape[0] >= n and rows.shape[1] == 4)


@ti.kernel
def _within(sq: _i64_1, r2: ti.i64, out: _u8_1):
    for i in range(out.shape[0]):
        out[i] = ti.u8(1) if sq[i] <= r2 else ti.u8(0)


def within_mask(rt, mask, shape, r2: int):
    """squared distance <= r2 of a flat uint8 ``ti.ndarray`` mask of ``shape`` already on the device."""
    sq = _sq_from_mask(mask, shape)
    out = ti.ndarray(ti.u8, shape=int(np.prod(shape)))
    _within(sq, r2, out)
    return out


def _squared_distance(rt, m: np.ndarray, radius=None):
    # a numpy mask is read in place on the CPU (copied on CUDA)
    flat = np.ascontiguousarray(m, np.uint8).reshape(-1)
    return _sq_from_mask(flat, m.shape) if radius is None else _truncated(flat, m.shape, radius)


def _sq_from_mask(mask, shape, graph=None):
    """Squared distances (flat, in the scratch ``g``) of a flat uint8 mask of ``shape``; ``graph``:
    the three passes as one compute graph (a Taichi ndarray mask only) or three launches, the same
    values; None: the graph where it has been checked (:data:`GRAPH_CHECKED`)."""
    nx, ny, nz = shape
    size = nx * ny * nz
    lines, n = max(ny * nz, nx * nz, nx * ny), max(shape)
    f, g = _scratch("f", ti.i64, size), _scratch("g", ti.i64, size)
    v, z = _scratch("v", ti.i32, lines * n), _scratch("z", ti.f64, lines * (n + 1))
    inf = int(INF)
    if graph is None:
        graph = host.arch_in(GRAPH_CHECKED) and isinstance(mask, ti.lang._ndarray.Ndarray)
    if graph:
        host.compiled_graph("edt passes", _build_passes_graph).run(
            {"f": f, "g": g, "mask": mask, "v": v, "z": z, "nx": nx, "ny": ny, "nz": nz, "inf": inf})
        return g
    bufs = {"f": f, "g": g}
    for p, (src, dst) in zip(_PASSES, _PASS_BUFFERS):
        p(bufs[src], mask, bufs[dst], v, z, nx, ny, nz, inf)
    return g


_PASS_BUFFERS = (("g", "g"), ("g", "f"), ("f", "g"))  # each pass's (source, destination) scratch
# where the three passes run as one compute graph by default: where test_taichi_edt_graph (graph
# against plain launches, bit for bit) has passed; CUDA once it has passed on a GPU
GRAPH_CHECKED = (ti.x64, ti.arm64)


def _build_passes_graph():
    """The three passes as one Taichi compute graph (launched from C++: a launch of these nine
    arguments cost ~0.14 ms of Taichi's Python on an H100's host, 3.75 a SLAM frame)."""
    A, K = ti.graph.Arg, ti.graph.ArgKind
    bufs = {n: A(K.NDARRAY, n, ti.i64, ndim=1) for n in ("f", "g")}
    mask = A(K.NDARRAY, "mask", ti.u8, ndim=1)
    v, z = A(K.NDARRAY, "v", ti.i32, ndim=1), A(K.NDARRAY, "z", ti.f64, ndim=1)
    sc = [A(K.SCALAR, n, ti.i32) for n in ("nx", "ny", "nz")] + [A(K.SCALAR, "inf", ti.i64)]
    builder = ti.graph.GraphBuilder()
    for p, (src, dst) in zip(_PASSES, _PASS_BUFFERS):
        builder.dispatch(p, bufs[src], mask, bufs[dst], v, z, *sc)
    return builder.compile()


@ti.kernel
def _capped_pass(src: _i64_1, mask: _u8_1, dst: _i64_1, axis: ti.template(), first: ti.template(), nx: ti.i32,
                 ny: ti.i32, nz: ti.i32, radius: ti.i32, cap: ti.i64):
    # the truncated transform's pass along ``axis``, a thread a voxel (see the Warp kernel)
    for i, j, k in ti.ndrange(nx, ny, nz):
        q, n, step = i, nx, ny * nz
        if ti.static(axis == 1):
            q, n, step = j, ny, nz
        elif ti.static(axis == 2):
            q, n, step = k, nz, 1
        r = (i * ny + j) * nz + k
        best = cap
        for t in range(-radius, radius + 1):
            p = q + t
            if 0 <= p < n:
                at = r + t * step
                v = cap
                if ti.static(first):
                    if mask[at] != 0:
                        v = ti.i64(0)
                else:
                    v = src[at]
                best = ti.min(best, v + ti.i64(t * t))
        dst[r] = best


def _truncated(mask, shape, radius: int):
    """Squared distances capped at (radius + 1)^2 (flat, in the scratch ``f``) of a flat uint8
    mask of ``shape`` (see the package docstring)."""
    nx, ny, nz = shape
    size = nx * ny * nz
    f, g = _scratch("f", ti.i64, size), _scratch("g", ti.i64, size)
    cap = (int(radius) + 1) ** 2
    _capped_pass(g, mask, f, 0, True, nx, ny, nz, int(radius), cap)
    _capped_pass(f, mask, g, 1, False, nx, ny, nz, int(radius), cap)
    _capped_pass(g, mask, f, 2, False, nx, ny, nz, int(radius), cap)
    return f
