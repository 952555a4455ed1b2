"""Warp normal equations: a thread per chunk of points sums its points' terms in a fixed order
and writes one row; the rows summed on the device in two fixed-order passes (or by the host);
the device search (package docstring) a round of four launches."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp, on_device_default
from hpec.kernels._warp_launch import Relauncher
from hpec.kernels.register import (BATCH, CHUNK, CONVERGED, MAX_ITERATIONS, NTERMS, RUNNING, S_A, S_EVALS, S_IT,
                                   S_LAM, S_MAXIT, S_NU, S_PRED, S_STATUS, S_SUMS, S_T, S_TN, S_TOL, S_XI, STATE,
                                   check_search, initial_state, levenberg_marquardt, solution_from_state)

wp = import_warp()

_vec30d = wp.types.vector(length=NTERMS, dtype=wp.float64)


@wp.func
def _chunk_sums(p: wp.array2d(dtype=wp.float64), c: int, chunk: int, T: wp.mat44d, packed: wp.array2d(dtype=wp.float64),
                sx: int, sy: int, sz: int, o: wp.vec3d, res: wp.float64, delta: wp.float64, cutoff: wp.float64):
    # the NTERMS sums of points [c * chunk, (c + 1) * chunk) under T, in point order
    one = wp.float64(1.0)
    zero = wp.float64(0.0)
    half = wp.float64(0.5)
    h0 = wp.float64(sx) - wp.float64(1.000001)
    h1 = wp.float64(sy) - wp.float64(1.000001)
    h2 = wp.float64(sz) - wp.float64(1.000001)
    acc = _vec30d()
    for j in range(chunk):
        n = c * chunk + j
        if n < p.shape[0]:
            x0 = T[0, 0] * p[n, 0] + T[0, 1] * p[n, 1] + T[0, 2] * p[n, 2] + T[0, 3]
            x1 = T[1, 0] * p[n, 0] + T[1, 1] * p[n, 1] + T[1, 2] * p[n, 2] + T[1, 3]
            x2 = T[2, 0] * p[n, 0] + T[2, 1] * p[n, 1] + T[2, 2] * p[n, 2] + T[2, 3]
            u0 = (x0 - o[0]) / res
            u1 = (x1 - o[1]) / res
            u2 = (x2 - o[2]) / res
            inside = int(1)
            if u0 < zero or u0 > h0 or u1 < zero or u1 > h1 or u2 < zero or u2 > h2:
                inside = 0
            u0 = wp.min(wp.max(u0, zero), h0)
            u1 = wp.min(wp.max(u1, zero), h1)
            u2 = wp.min(wp.max(u2, zero), h2)
            i0 = int(wp.floor(u0))
            i1 = int(wp.floor(u1))
            i2 = int(wp.floor(u2))
            f0 = u0 - wp.float64(i0)
            f1 = u1 - wp.float64(i1)
            f2 = u2 - wp.float64(i2)
            d = zero
            g0 = zero
            g1 = zero
            g2 = zero
            for dx in range(2):
                wx = one - f0
                if dx == 1:
                    wx = f0
                for dy in range(2):
                    wy = one - f1
                    if dy == 1:
                        wy = f1
                    for dz in range(2):
                        wz = one - f2
                        if dz == 1:
                            wz = f2
                        wgt = wx * wy * wz
                        row = ((i0 + dx) * sy + (i1 + dy)) * sz + (i2 + dz)
                        d += wgt * packed[row, 0]
                        g0 += wgt * packed[row, 1]
                        g1 += wgt * packed[row, 2]
                        g2 += wgt * packed[row, 3]
            w = zero
            if inside == 1 and d <= cutoff:
                w = one
                if d > delta:
                    w = delta / wp.max(d, wp.float64(1e-12))
            if w > zero:
                rho = half * d * d
                if d > delta:
                    rho = delta * (d - half * delta)
                acc[27] += rho
                J = wp.vector(x1 * g2 - x2 * g1, x2 * g0 - x0 * g2, x0 * g1 - x1 * g0, g0, g1, g2, length=6,
                              dtype=wp.float64)
                k = int(0)
                for a in range(6):
                    acc[21 + a] += w * J[a] * d
                    for b in range(a, 6):
                        acc[k] += w * J[a] * J[b]
                        k += 1
            else:
                acc[27] += half * delta * cutoff
            if inside == 1 and d <= delta:
                acc[28] += one
                acc[29] += d * d
    return acc


@wp.kernel
def _accumulate(p: wp.array2d(dtype=wp.float64), T: wp.mat44d, packed: wp.array2d(dtype=wp.float64),
                sx: int, sy: int, sz: int, o: wp.vec3d, res: wp.float64, delta: wp.float64,
                cutoff: wp.float64, out: wp.array2d(dtype=wp.float64), chunk: int):
    c = wp.tid()
    acc = _chunk_sums(p, c, chunk, T, packed, sx, sy, sz, o, res, delta, cutoff)
    for k in range(NTERMS):
        out[c, k] = acc[k]


@wp.func
def _pose(st: wp.array(dtype=wp.float64), at: int):
    return wp.mat44d(st[at + 0], st[at + 1], st[at + 2], st[at + 3], st[at + 4], st[at + 5], st[at + 6], st[at + 7],
                     st[at + 8], st[at + 9], st[at + 10], st[at + 11], st[at + 12], st[at + 13], st[at + 14],
                     st[at + 15])


@wp.kernel
def _accumulate_lm(p: wp.array2d(dtype=wp.float64), st: wp.array(dtype=wp.float64),
                   packed: wp.array2d(dtype=wp.float64), sx: int, sy: int, sz: int, o: wp.vec3d, res: wp.float64,
                   delta: wp.float64, cutoff: wp.float64, out: wp.array2d(dtype=wp.float64), chunk: int):
    # the device search's evaluation at its candidate pose; nothing once the search has ended
    c = wp.tid()
    if st[S_STATUS] != wp.float64(RUNNING):
        return
    acc = _chunk_sums(p, c, chunk, _pose(st, S_TN), packed, sx, sy, sz, o, res, delta, cutoff)
    for k in range(NTERMS):
        out[c, k] = acc[k]


PARTS = wp.constant(128)  # first-level partial sums of the device reduction


@wp.kernel
def _sum_rows(rows: wp.array2d(dtype=wp.float64), part: wp.array2d(dtype=wp.float64), st: wp.array(dtype=wp.float64)):
    # part[s, k] = rows[s, k] + rows[s + PARTS, k] + ... (a fixed order: a run repeats bit for bit);
    # nothing once a device search (st) has ended
    k, s = wp.tid()
    if st[S_STATUS] != wp.float64(RUNNING):
        return
    acc = wp.float64(0.0)
    for r in range(s, rows.shape[0], PARTS):
        acc += rows[r, k]
    part[s, k] = acc


@wp.kernel
def _sum_parts(part: wp.array2d(dtype=wp.float64), total: wp.array(dtype=wp.float64), st: wp.array(dtype=wp.float64)):
    k = wp.tid()
    if st[S_STATUS] != wp.float64(RUNNING):
        return
    acc = wp.float64(0.0)
    for s in range(part.shape[0]):
        acc += part[s, k]
    total[k] = acc


@wp.func
def _a(r: int, c: int):
    return S_A + r * 7 + c  # the augmented system's element (r, c) in the state


@wp.kernel
def _lm_update(st: wp.array(dtype=wp.float64), sums: wp.array(dtype=wp.float64)):
    # one thread: take or refuse the evaluated candidate, then the next step (the host loop's
    # decisions in the same order: hpec.kernels.register.levenberg_marquardt)
    if st[S_STATUS] != wp.float64(RUNNING):
        return
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    two = wp.float64(2.0)
    ev = st[S_EVALS]
    st[S_EVALS] = ev + one
    if ev == zero:  # the sums at T0
        for k in range(NTERMS):
            st[S_SUMS + k] = sums[k]
    else:
        cost = st[S_SUMS + 27]
        cn = sums[27]
        pred = st[S_PRED]
        if cn < cost and pred > zero:
            g = two * (cost - cn) / pred - one
            st[S_LAM] = st[S_LAM] * wp.max(one / wp.float64(3.0), one - g * g * g)
            st[S_NU] = two
            for k in range(16):
                st[S_T + k] = st[S_TN + k]
            for k in range(NTERMS):
                st[S_SUMS + k] = sums[k]
            if st[S_IT] == st[S_MAXIT]:
                st[S_STATUS] = wp.float64(MAX_ITERATIONS)
                return
            st[S_IT] = st[S_IT] + one
        else:
            st[S_LAM] = st[S_LAM] * st[S_NU]
            st[S_NU] = st[S_NU] * two
            if st[S_LAM] > wp.float64(1e8):
                st[S_STATUS] = wp.float64(CONVERGED)  # no step lowers the cost any more
                return
    # (H + lam diag(diag(H) + 1e-12)) xi = -b by Gaussian elimination with partial pivoting
    lam = st[S_LAM]
    k = int(0)
    for r in range(6):
        for c in range(r, 6):
            st[_a(r, c)] = st[S_SUMS + k]
            st[_a(c, r)] = st[S_SUMS + k]
            k += 1
    for r in range(6):
        st[_a(r, r)] = st[_a(r, r)] + lam * (st[_a(r, r)] + wp.float64(1e-12))
        st[_a(r, 6)] = -st[S_SUMS + 21 + r]
    for c in range(6):
        piv = c
        for r in range(c + 1, 6):
            if wp.abs(st[_a(r, c)]) > wp.abs(st[_a(piv, c)]):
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
    big = zero
    for i in range(6):
        r = 5 - i
        x = st[_a(r, 6)]
        for c in range(r + 1, 6):
            x = x - st[_a(r, c)] * st[S_XI + c]
        st[S_XI + r] = x / st[_a(r, r)]
        big = wp.max(big, wp.abs(st[S_XI + r]))
    if big < st[S_TOL]:
        st[S_STATUS] = wp.float64(CONVERGED)
        return
    # predicted decrease -(b xi + xi H xi / 2), H from the sums' upper triangle
    bx = zero
    xhx = zero
    for r in range(6):
        bx = bx + st[S_SUMS + 21 + r] * st[S_XI + r]
        hx = zero
        for c in range(6):
            lo = wp.min(r, c)
            hi = wp.max(r, c)
            hx = hx + st[S_SUMS + lo * 6 - lo * (lo - 1) // 2 + hi - lo] * st[S_XI + c]
        xhx = xhx + st[S_XI + r] * hx
    st[S_PRED] = -(bx + wp.float64(0.5) * xhx)
    # Tn = exp(xi) T: Rodrigues as fiducial_nav.so3.exp_so3
    w = wp.vec3d(st[S_XI + 0], st[S_XI + 1], st[S_XI + 2])
    th = wp.sqrt(wp.dot(w, w))
    K = wp.skew(w)
    K2 = K * K
    R = wp.identity(n=3, dtype=wp.float64)
    if th < wp.float64(1e-9):
        R = R + K + wp.float64(0.5) * K2
    else:
        R = R + (wp.sin(th) / th) * K + ((one - wp.cos(th)) / (th * th)) * K2
    for r in range(3):
        for c in range(4):
            v = zero
            for j in range(3):
                v = v + R[r, j] * st[S_T + j * 4 + c]
            if c == 3:
                v = v + st[S_XI + 3 + r]
            st[S_TN + r * 4 + c] = v
    for c in range(4):
        st[S_TN + 12 + c] = st[S_T + 12 + c]


def upload_field(rt, packed):
    return wp.array(packed, dtype=wp.float64, device=rt.device)


class _Shared:
    def __init__(self, dev):
        self.part = wp.zeros((PARTS, NTERMS), dtype=wp.float64, device=dev)
        self.total = wp.zeros(NTERMS, dtype=wp.float64, device=dev)
        self.idle = wp.zeros(STATE, dtype=wp.float64, device=dev)
        self.rec = Relauncher()


_SHARED: dict = {}  # device -> _Shared


class RegisterPlan:
    """``chunk``: points a thread (default: ``CHUNK`` on the CPU, 4 on CUDA, where 2,000-3,000
    threads of 16 points each left the GPU idle); ``device_sum``: the rows summed on the device
    in two fixed-order passes and 30 numbers read back (default on CUDA) instead of every row
    read back and summed by numpy."""

    def __init__(self, rt, p, packed, shape, origin, res, delta, cutoff, chunk=None, device_sum=None):
        dev = self.dev = rt.device
        self.backend = rt.backend
        self.chunk = int(chunk) if chunk is not None else (4 if rt.is_cuda else CHUNK)
        if self.chunk < 1:
            raise ValueError(f"chunk must be a positive number of points, got {chunk}")
        self.device_sum = rt.is_cuda if device_sum is None else bool(device_sum)
        if isinstance(p, wp.array):  # already on the device (a points plan's valid_points)
            if p.dtype != wp.float64 or p.ndim != 2 or p.shape[1] != 3:
                raise ValueError(f"device points must be a float64 (N, 3) Warp array, got {p.dtype} {p.shape}")
            if wp.get_device(p.device) != wp.get_device(dev):
                raise ValueError(f"points are on {p.device}, the plan on {dev}")
            self.p = p
        else:
            self.p = wp.array(p, dtype=wp.float64, device=dev)
        self.packed = packed
        self.nchunks = -(-p.shape[0] // self.chunk)
        self.out = wp.zeros((self.nchunks, NTERMS), dtype=wp.float64, device=dev)
        # the sums' buffers, the idle state (zeros, never written: a state that never ends gives
        # plain sums) and the recorded launches are the device's, shared by its plans (a SLAM
        # run makes one plan a frame): their launches run in stream order, each plan's after the last
        sh = _SHARED.get(str(dev))
        if sh is None:
            sh = _SHARED[str(dev)] = _Shared(dev)
        self.part, self.total, self.idle, self.rec = sh.part, sh.total, sh.idle, sh.rec
        self.args = (shape[0], shape[1], shape[2], wp.vec3d(*origin), wp.float64(res), wp.float64(delta),
                     wp.float64(cutoff))

    def normal_equations(self, T):
        Tm = wp.mat44d(*np.asarray(T, np.float64).ravel())
        self.rec.launch(_accumulate, self.nchunks, [self.p, Tm, self.packed, *self.args, self.out, self.chunk], self.dev)
        if not self.device_sum:
            return self.out.numpy().sum(axis=0)
        self._sum(self.idle)
        return self.total.numpy()

    def _sum(self, st, record: bool = False):
        """The rows summed on the device (``record``: the two commands returned, not launched;
        the search's slot of the recorded commands, apart from the plain sums')."""
        slot = "search" if record else None
        cmds = [self.rec.command(_sum_rows, (NTERMS, PARTS), [self.out, self.part, st], self.dev, slot),
                self.rec.command(_sum_parts, NTERMS, [self.part, self.total, st], self.dev, slot)]
        if not record:
            for c in cmds:
                c.launch()
        return cmds

    def solve(self, T0, tol, max_iterations, on_device=None, batch=BATCH):
        """The search (package docstring): on the device if ``on_device`` (None: on CUDA), else
        the host loop over :meth:`normal_equations`."""
        check_search(tol, max_iterations, batch)
        if not on_device_default(on_device, self.backend, self.dev):
            return levenberg_marquardt(self.normal_equations, T0, tol, max_iterations)
        st = wp.array(initial_state(T0, tol, max_iterations), dtype=wp.float64, device=self.dev)
        # a round's four launches recorded once and relaunched: the same arguments every round, and
        # a full wp.launch packs them anew each time (tens of microseconds each on a GPU's host)
        # (the device's commands, kept between plans: only the arguments that changed are set)
        rnd = [self.rec.command(_accumulate_lm, self.nchunks, [self.p, st, self.packed, *self.args, self.out, self.chunk],
                                self.dev),
               *self._sum(st, record=True),
               self.rec.command(_lm_update, 1, [st, self.total], self.dev)]
        while True:
            for _ in range(batch):
                for cmd in rnd:
                    cmd.launch()
            host = st.numpy()
            if host[S_STATUS] != RUNNING:
                return solution_from_state(host)
