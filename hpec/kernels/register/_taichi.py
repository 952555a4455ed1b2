"""Taichi normal equations: a thread per chunk of points sums its points' terms in a fixed order
and writes one row; the host sums the rows, or, in the device search (package docstring), two
fixed-order passes on the device, a round of the search one launch."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import threading

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels._taichi_host import arch_in, compiled_graph, program_id
from hpec.kernels.register import (BATCH, CHUNK, CONVERGED, MAX_ITERATIONS, NTERMS, RUNNING, S_A, S_EVALS, S_IT,
                                   S_LAM, S_MAXIT, S_NU, S_PRED, S_STATUS, S_SUMS, S_T, S_TN, S_TOL, S_XI, STATE,
                                   check_search, initial_state, levenberg_marquardt, search_on_device_default,
                                   solution_from_state)

ti = import_taichi()

_f64_1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
_f64_2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
PARTS = 128  # first-level partial sums of the device search's reduction
_mat34 = ti.types.matrix(3, 4, ti.f64)
_vec3 = ti.types.vector(3, ti.f64)


@ti.func
def _chunk_sums(p: ti.template(), c, chunk, T, packed: ti.template(), sx, sy, sz, o, res, delta, cutoff):
    # the NTERMS sums of points [c * chunk, (c + 1) * chunk) under T (3x4), in point order
    npts = p.shape[0]
    acc = ti.Vector.zero(ti.f64, NTERMS)
    for j in range(chunk):
        n = c * chunk + j
        if n < npts:
            x = ti.Vector([0.0, 0.0, 0.0], dt=ti.f64)
            for r in ti.static(range(3)):
                x[r] = T[r, 0] * p[n, 0] + T[r, 1] * p[n, 1] + T[r, 2] * p[n, 2] + T[r, 3]
            u = (x - o) / res
            hi = ti.Vector([ti.cast(sx, ti.f64) - ti.f64(1.000001), ti.cast(sy, ti.f64) - ti.f64(1.000001),
                            ti.cast(sz, ti.f64) - ti.f64(1.000001)], dt=ti.f64)
            inside = 1
            for a in ti.static(range(3)):
                if u[a] < 0.0 or u[a] > hi[a]:
                    inside = 0
                u[a] = ti.min(ti.max(u[a], 0.0), hi[a])
            i0 = ti.cast(ti.floor(u[0]), ti.i64)
            i1 = ti.cast(ti.floor(u[1]), ti.i64)
            i2 = ti.cast(ti.floor(u[2]), ti.i64)
            f = u - ti.Vector([ti.cast(i0, ti.f64), ti.cast(i1, ti.f64), ti.cast(i2, ti.f64)], dt=ti.f64)
            syz = ti.cast(sy, ti.i64) * sz
            base = i0 * syz + i1 * sz + i2
            s = ti.Vector([0.0, 0.0, 0.0, 0.0], dt=ti.f64)
            for dx, dy, dz in ti.static(ti.ndrange(2, 2, 2)):
                wgt = (f[0] if dx else 1.0 - f[0]) * (f[1] if dy else 1.0 - f[1]) * (f[2] if dz else 1.0 - f[2])
                row = base + dx * syz + dy * sz + dz
                for k in ti.static(range(4)):
                    s[k] += wgt * packed[row, k]
            d = s[0]
            g = ti.Vector([s[1], s[2], s[3]], dt=ti.f64)
            w = ti.f64(0.0)
            if inside == 1 and d <= cutoff:
                w = ti.f64(1.0)
                if d > delta:
                    w = delta / ti.max(d, ti.f64(1e-12))
            if w > 0.0:
                rho = 0.5 * d * d
                if d > delta:
                    rho = delta * (d - 0.5 * delta)
                acc[27] += rho
                xg = x.cross(g)
                J = ti.Vector([xg[0], xg[1], xg[2], g[0], g[1], g[2]], dt=ti.f64)
                for a in ti.static(range(6)):
                    acc[21 + a] += w * J[a] * d
                    for b in ti.static(range(a, 6)):
                        acc[a * 6 - a * (a - 1) // 2 + b - a] += w * J[a] * J[b]
            else:
                acc[27] += 0.5 * delta * cutoff
            if inside == 1 and d <= delta:
                acc[28] += 1.0
                acc[29] += d * d
    return acc


@ti.kernel
def _accumulate(p: _f64_2, T: _mat34, packed: _f64_2, sx: ti.i32, sy: ti.i32, sz: ti.i32, o0: ti.f64, o1: ti.f64,
                o2: ti.f64, res: ti.f64, delta: ti.f64, cutoff: ti.f64, out: _f64_2):
    # the field's origin as three scalars: a vector argument costs ~40 us more a launch in Python
    for c in range(out.shape[0]):
        acc = _chunk_sums(p, c, CHUNK, T, packed, sx, sy, sz, _vec3(o0, o1, o2), res, delta, cutoff)
        for k in ti.static(range(NTERMS)):
            out[c, k] = acc[k]


@ti.func
def _a(r, c):
    return S_A + r * 7 + c  # the augmented system's element (r, c) in the state


@ti.kernel
def _lm_round(p: _f64_2, st: _f64_1, packed: _f64_2, sx: ti.i32, sy: ti.i32, sz: ti.i32, o0: ti.f64, o1: ti.f64,
              o2: ti.f64, res: ti.f64, delta: ti.f64, cutoff: ti.f64, out: _f64_2, part: _f64_2, total: _f64_1):
    # one round of the device search (package docstring), four passes of one launch: the sums at
    # the candidate pose (a thread a chunk), their two fixed-order reductions, and one thread
    # taking or refusing the candidate and solving for the next step (the host loop's decisions in
    # the same order: hpec.kernels.register.levenberg_marquardt); nothing once the search ended
    nrows = (p.shape[0] + CHUNK - 1) // CHUNK  # out may hold more rows (kept buffers grow only)
    for c in range(nrows):
        if st[S_STATUS] == RUNNING:
            T = _mat34([[st[S_TN + r * 4 + k] for k in ti.static(range(4))] for r in ti.static(range(3))])
            acc = _chunk_sums(p, c, CHUNK, T, packed, sx, sy, sz, _vec3(o0, o1, o2), res, delta, cutoff)
            for k in ti.static(range(NTERMS)):
                out[c, k] = acc[k]
    for k, s in ti.ndrange(NTERMS, PARTS):
        if st[S_STATUS] == RUNNING:
            acc = ti.f64(0.0)
            for q in range((nrows - s + PARTS - 1) // PARTS):
                acc += out[s + q * PARTS, k]
            part[s, k] = acc
    for k in range(NTERMS):
        if st[S_STATUS] == RUNNING:
            acc = ti.f64(0.0)
            for s in range(PARTS):
                acc += part[s, k]
            total[k] = acc
    ti.loop_config(serialize=True)
    for _ in range(1):
        _lm_update(st, total)


@ti.func
def _lm_update(st: ti.template(), sums: ti.template()):
    if st[S_STATUS] == RUNNING:
        one = ti.f64(1.0)
        ev = st[S_EVALS]
        st[S_EVALS] = ev + one
        step = True
        if ev == 0.0:  # the sums at T0
            for k in range(NTERMS):
                st[S_SUMS + k] = sums[k]
        else:
            cost = st[S_SUMS + 27]
            cn = sums[27]
            pred = st[S_PRED]
            if cn < cost and pred > 0.0:
                g = ti.f64(2.0) * (cost - cn) / pred - one
                st[S_LAM] = st[S_LAM] * ti.max(one / ti.f64(3.0), one - g * g * g)
                st[S_NU] = ti.f64(2.0)
                for k in range(16):
                    st[S_T + k] = st[S_TN + k]
                for k in range(NTERMS):
                    st[S_SUMS + k] = sums[k]
                if st[S_IT] == st[S_MAXIT]:
                    st[S_STATUS] = ti.cast(MAX_ITERATIONS, ti.f64)
                    step = False
                else:
                    st[S_IT] = st[S_IT] + one
            else:
                st[S_LAM] = st[S_LAM] * st[S_NU]
                st[S_NU] = st[S_NU] * ti.f64(2.0)
                if st[S_LAM] > ti.f64(1e8):
                    st[S_STATUS] = ti.cast(CONVERGED, ti.f64)  # no step lowers the cost any more
                    step = False
        if step:
            _lm_step(st)


@ti.func
def _lm_step(st: ti.template()):
    # (H + lam diag(diag(H) + 1e-12)) xi = -b by Gaussian elimination with partial pivoting
    lam = st[S_LAM]
    for r in range(6):
        for c in range(r, 6):
            h = st[S_SUMS + r * 6 - r * (r - 1) // 2 + c - r]
            st[_a(r, c)] = h
            st[_a(c, r)] = h
    for r in range(6):
        st[_a(r, r)] = st[_a(r, r)] + lam * (st[_a(r, r)] + ti.f64(1e-12))
        st[_a(r, 6)] = -st[S_SUMS + 21 + r]
    for c in range(6):
        piv = c
        for r in range(c + 1, 6):
            if ti.abs(st[_a(r, c)]) > ti.abs(st[_a(piv, c)]):
                piv = r
        if piv != c:
            for j in range(c, 7):
                v = st[_a(c, j)]
                st[_a(c, j)] = st[_a(piv, j)]
                st[_a(piv, j)] = v
        for r in range(c + 1, 6):
            f = st[_a(r, c)] / st[_a(c, c)]
            for j in range(c + 1, 7):
                st[_a(r, j)] = st[_a(r, j)] - f * st[_a(c, j)]
    big = ti.f64(0.0)
    for i in range(6):
        r = 5 - i
        x = st[_a(r, 6)]
        for c in range(r + 1, 6):
            x = x - st[_a(r, c)] * st[S_XI + c]
        st[S_XI + r] = x / st[_a(r, r)]
        big = ti.max(big, ti.abs(st[S_XI + r]))
    if big < st[S_TOL]:
        st[S_STATUS] = ti.cast(CONVERGED, ti.f64)
    else:
        # predicted decrease -(b xi + xi H xi / 2), H from the sums' upper triangle
        bx = ti.f64(0.0)
        xhx = ti.f64(0.0)
        for r in range(6):
            bx = bx + st[S_SUMS + 21 + r] * st[S_XI + r]
            hx = ti.f64(0.0)
            for c in range(6):
                lo = ti.min(r, c)
                hi = ti.max(r, c)
                hx = hx + st[S_SUMS + lo * 6 - lo * (lo - 1) // 2 + hi - lo] * st[S_XI + c]
            xhx = xhx + st[S_XI + r] * hx
        st[S_PRED] = -(bx + ti.f64(0.5) * xhx)
        # Tn = exp(xi) T: Rodrigues as fiducial_nav.so3.exp_so3
        w = ti.Vector([st[S_XI + 0], st[S_XI + 1], st[S_XI + 2]], dt=ti.f64)
        th = ti.sqrt(w.dot(w))
        K = ti.Matrix([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]], dt=ti.f64)
        K2 = K @ K
        R = ti.Matrix.identity(ti.f64, 3)
        if th < ti.f64(1e-9):
            R = R + K + ti.f64(0.5) * K2
        else:
            R = R + (ti.sin(th) / th) * K + ((ti.f64(1.0) - ti.cos(th)) / (th * th)) * K2
        for r in ti.static(range(3)):
            for c in ti.static(range(4)):
                v = ti.f64(0.0)
                for j in ti.static(range(3)):
                    v = v + R[r, j] * st[S_T + j * 4 + c]
                if c == 3:
                    v = v + st[S_XI + 3 + r]
                st[S_TN + r * 4 + c] = v
        for c in range(4):
            st[S_TN + 12 + c] = st[S_T + 12 + c]


@ti.kernel
def _read_state(st: _f64_1, host: _f64_1):
    for k in range(STATE):
        host[k] = st[k]


@ti.kernel
def _write_state(host: _f64_1, st: _f64_1):
    # the search's initial state from a numpy argument (one launch; an ndarray's from_numpy cost
    # ~0.26 ms on an H100's host)
    for k in range(STATE):
        st[k] = host[k]


def upload_field(rt, packed):
    a = ti.ndarray(ti.f64, shape=packed.shape)
    a.from_numpy(packed)
    return a


_ROUNDS: dict = {}
# where the search's rounds run as a compute graph by default: Taichi 1.7's own tests cover
# graphs on Vulkan / OpenGL only; this project's test_taichi_round_graph (graph against plain
# launches, bit for bit) passed on x64 (2026-12-22, the VM: the device search 15-25 % faster there)
# and on CUDA (2026-12-22, an H100: the 3DMatch frames' search 3.1 -> 1.9 ms and 4.1 -> 2.5 ms)
GRAPH_CHECKED = (ti.x64, ti.arm64, ti.cuda)


def _round_graph(batch: int):
    """(compiled graph, argument names) of ``batch`` launches of :func:`_lm_round`: a Taichi
    compute graph launches them from C++ with the arguments set once (Taichi's Python sets each
    launch's 15 arguments itself otherwise: 219 us a launch on the H100's host, 2026-12-22). One a
    batch size and Taichi program."""
    def build():
        A, K = ti.graph.Arg, ti.graph.ArgKind
        args = [A(K.NDARRAY, "p", ti.f64, ndim=2), A(K.NDARRAY, "st", ti.f64, ndim=1),
                A(K.NDARRAY, "packed", ti.f64, ndim=2)]
        args += [A(K.SCALAR, n, ti.i32) for n in ("sx", "sy", "sz")]
        args += [A(K.SCALAR, n, ti.f64) for n in ("o0", "o1", "o2", "res", "delta", "cutoff")]
        args += [A(K.NDARRAY, "out", ti.f64, ndim=2), A(K.NDARRAY, "part", ti.f64, ndim=2),
                 A(K.NDARRAY, "total", ti.f64, ndim=1)]
        builder = ti.graph.GraphBuilder()
        for _ in range(batch):
            builder.dispatch(_lm_round, *args)
        return builder.compile(), [a.name for a in args]

    return compiled_graph(("lm rounds", batch), build)


def _round_buffers(chunks: int):
    """The device search's buffers (out, part, total, state), kept between plans of this thread
    (a SLAM loop makes a plan a frame: creating four ndarrays cost ~0.5 ms a frame on the H100's
    host), ``out`` remade bigger when a search needs more chunks (the rounds read only their own).
    A search uses them only inside ``solve``."""
    key = (threading.get_ident(), program_id())  # a re-initialised Taichi: new buffers
    got = _ROUNDS.get(key)
    if got is None:
        got = _ROUNDS[key] = [None, ti.ndarray(ti.f64, shape=(PARTS, NTERMS)), ti.ndarray(ti.f64, shape=NTERMS),
                              ti.ndarray(ti.f64, shape=STATE)]
    if got[0] is None or got[0].shape[0] < chunks:  # grown by a quarter at least: a frame's points vary
        have = got[0].shape[0] if got[0] is not None else 0
        got[0] = ti.ndarray(ti.f64, shape=(max(chunks, int(1.25 * have)), NTERMS))
    return tuple(got)


class RegisterPlan:
    def __init__(self, rt, p, packed, shape, origin, res, delta, cutoff):
        self.backend, self.device = rt.backend, rt.device
        if isinstance(p, np.ndarray):
            self.p = ti.ndarray(ti.f64, shape=p.shape)
            self.p.from_numpy(p)
        else:  # already on the device (a points plan's valid_points)
            if p.dtype != ti.f64 or len(p.shape) != 2 or p.shape[1] != 3:
                raise ValueError(f"device points must be a float64 (N, 3) Taichi ndarray, got {p.dtype} {p.shape}")
            self.p = p
        self.packed = packed
        # a numpy output: Taichi writes it in place on the CPU (and copies it back from a GPU),
        # ~0.4 ms cheaper a call than an ndarray's to_numpy()
        self.out = np.zeros((-(-p.shape[0] // CHUNK), NTERMS))
        self.args = (shape[0], shape[1], shape[2], *(float(v) for v in origin), res, delta, cutoff)

    def normal_equations(self, T):
        _accumulate(self.p, ti.Matrix(np.asarray(T, np.float64)[:3, :4], dt=ti.f64), self.packed, *self.args, self.out)
        return self.out.sum(axis=0)

    def solve(self, T0, tol, max_iterations, on_device=None, batch=BATCH, graph=None):
        """The search (package docstring): on the device if ``on_device`` (None: always, see
        :func:`hpec.kernels.register.search_on_device_default`), else
        the host loop over :meth:`normal_equations`. ``graph``: each batch of rounds as one Taichi
        compute graph (:func:`_round_graph`) or as ``batch`` launches; the same results. None:
        the graph where it has been checked (:data:`GRAPH_CHECKED`: the CPU and CUDA)."""
        check_search(tol, max_iterations, batch)
        if not search_on_device_default(on_device, self.backend, self.device):
            return levenberg_marquardt(self.normal_equations, T0, tol, max_iterations)
        out, part, total, st = _round_buffers(self.out.shape[0])
        _write_state(initial_state(T0, tol, max_iterations), st)
        host = np.zeros(STATE)
        if graph is None:
            graph = arch_in(GRAPH_CHECKED)
        if graph:
            compiled, names = _round_graph(batch)
            args = dict(zip(names, (self.p, st, self.packed, *self.args, out, part, total)))
        while True:
            if graph:
                compiled.run(args)  # ``batch`` rounds, launched from C++
            else:
                for _ in range(batch):
                    _lm_round(self.p, st, self.packed, *self.args, out, part, total)
            _read_state(st, host)  # a numpy argument: copied back from a GPU when the kernel ends
            if host[S_STATUS] != RUNNING:
                return solution_from_state(host)
