"""One MEKF step (:meth:`fiducial_nav.mekf.MEKF.step`: predict over ``dt``, then the update with
its reset) as one single-threaded float64 Warp kernel on the CPU: the same operations in the
same order as the numpy code (12x12 products, the 6x6 innovation covariance inverted by
Gauss-Jordan with partial pivoting where numpy calls LAPACK), so the states agree to rounding.
The kernel returns the predicted state, the normalised innovation squared and the updated state;
the filter's logic (gating, rejections, restarts) stays in Python, shared with numpy.
"""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from fiducial_nav._math_warp import exp_so3 as _exp_so3
from fiducial_nav._math_warp import mat66d, pivot_row
from fiducial_nav._math_warp import skew as _skew
from hpec.backends import import_warp

wp = import_warp()

mat12 = wp.types.matrix(shape=(12, 12), dtype=wp.float64)
mat6 = mat66d
mat126 = wp.types.matrix(shape=(12, 6), dtype=wp.float64)
vec12 = wp.types.vector(length=12, dtype=wp.float64)
vec6 = wp.types.vector(length=6, dtype=wp.float64)

# state vector layout (in and out): p 3, v 3, R 9 (row-major), w 3, P 144 (row-major)
STATE = 162


@wp.func
def _log_so3(R: wp.mat33d):
    c = wp.min(wp.float64(1.0), wp.max(wp.float64(-1.0), (R[0, 0] + R[1, 1] + R[2, 2] - wp.float64(1.0)) / wp.float64(2.0)))
    th = wp.acos(c)
    v = wp.vec3d(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    if th < wp.float64(1e-6):
        return wp.float64(0.5) * v
    pi = wp.float64(3.141592653589793)
    if th > pi - wp.float64(1e-6):  # near pi: from the symmetric part
        A = (R + wp.identity(n=3, dtype=wp.float64)) / wp.float64(2.0)
        i = int(0)
        if A[1, 1] > A[i, i]:
            i = 1
        if A[2, 2] > A[i, i]:
            i = 2
        axis = wp.vec3d(A[0, i], A[1, i], A[2, i]) / wp.sqrt(wp.max(A[i, i], wp.float64(1e-300)))
        if wp.dot(axis, v) >= wp.float64(0.0):
            return th * axis
        return -th * axis
    return th / (wp.float64(2.0) * wp.sin(th)) * v


@wp.func
def _load(s: wp.array(dtype=wp.float64), o: int):
    P = mat12()
    for i in range(12):
        for j in range(12):
            P[i, j] = s[o + 18 + 12 * i + j]
    return P


@wp.func
def _store(s: wp.array(dtype=wp.float64), o: int, p: wp.vec3d, v: wp.vec3d, R: wp.mat33d, w: wp.vec3d, P: mat12):
    for k in range(3):
        s[o + k] = p[k]
        s[o + 3 + k] = v[k]
        s[o + 15 + k] = w[k]
        for j in range(3):
            s[o + 6 + 3 * k + j] = R[k, j]
    for i in range(12):
        for j in range(12):
            s[o + 18 + 12 * i + j] = P[i, j]


@wp.kernel
def mekf_step(state: wp.array(dtype=wp.float64), Q: wp.array2d(dtype=wp.float64), meas_R: wp.array(dtype=wp.mat33d),
              meas_t: wp.array(dtype=wp.vec3d), Rmd: wp.array(dtype=wp.float64), dt: wp.array(dtype=wp.float64),
              has_meas: int, out: wp.array(dtype=wp.float64)):
    # out: [predicted state (STATE), nis, updated state (STATE)]
    h = dt[0]
    p = wp.vec3d(state[0], state[1], state[2])
    v = wp.vec3d(state[3], state[4], state[5])
    R = wp.mat33d(state[6], state[7], state[8], state[9], state[10], state[11], state[12], state[13], state[14])
    w = wp.vec3d(state[15], state[16], state[17])
    P = _load(state, 0)
    # predict
    F = wp.identity(n=12, dtype=wp.float64)
    Er = _exp_so3(-w * h)
    for k in range(3):
        F[k, 3 + k] = h
        F[6 + k, 9 + k] = h
        for j in range(3):
            F[6 + k, 6 + j] = Er[k, j]
    Qm = mat12()
    for i in range(12):
        for j in range(12):
            Qm[i, j] = Q[i, j]
    p = p + v * h
    R = R @ _exp_so3(w * h)
    P = F @ P @ wp.transpose(F) + Qm
    P = (P + wp.transpose(P)) / wp.float64(2.0)
    _store(out, 0, p, v, R, w, P)
    if has_meas == 0:
        return
    # innovation, its covariance (H selects p and dtheta: states 0-2 and 6-8), NIS
    tm = meas_t[0]
    e = _log_so3(wp.transpose(R) @ meas_R[0])
    y = vec6(tm[0] - p[0], tm[1] - p[1], tm[2] - p[2], e[0], e[1], e[2])
    PHt = mat126()
    for i in range(12):
        for j in range(6):
            jj = j
            if j >= 3:
                jj = j + 3
            PHt[i, j] = P[i, jj]
    S = mat6()
    for i in range(6):
        ii = i
        if i >= 3:
            ii = i + 3
        for j in range(6):
            S[i, j] = PHt[ii, j]
        S[i, i] = S[i, i] + Rmd[i]
    # inverse of S: Gauss-Jordan with partial pivoting
    A = S
    Si = wp.identity(n=6, dtype=wp.float64)
    for col in range(6):
        piv = pivot_row(A, col)
        if piv != col:
            for j in range(6):
                t1 = A[col, j]
                A[col, j] = A[piv, j]
                A[piv, j] = t1
                t2 = Si[col, j]
                Si[col, j] = Si[piv, j]
                Si[piv, j] = t2
        d = A[col, col]
        for j in range(6):
            A[col, j] = A[col, j] / d
            Si[col, j] = Si[col, j] / d
        for r in range(6):
            if r != col:
                f = A[r, col]
                for j in range(6):
                    A[r, j] = A[r, j] - f * A[col, j]
                    Si[r, j] = Si[r, j] - f * Si[col, j]
    out[STATE] = wp.dot(y, Si @ y)
    # update (Joseph form) and reset
    K = PHt @ Si
    dx = K @ y
    Am = wp.identity(n=12, dtype=wp.float64)
    for i in range(12):
        for j in range(6):
            jj = j
            if j >= 3:
                jj = j + 3
            Am[i, jj] = Am[i, jj] - K[i, j]
    KRK = mat12()
    for i in range(12):
        for j in range(12):
            s = wp.float64(0.0)
            for k in range(6):
                s += K[i, k] * Rmd[k] * K[j, k]
            KRK[i, j] = s
    P = Am @ P @ wp.transpose(Am) + KRK
    dth = wp.vec3d(dx[6], dx[7], dx[8])
    p = p + wp.vec3d(dx[0], dx[1], dx[2])
    v = v + wp.vec3d(dx[3], dx[4], dx[5])
    R = R @ _exp_so3(dth)
    w = w + wp.vec3d(dx[9], dx[10], dx[11])
    G = wp.identity(n=12, dtype=wp.float64)
    Gs = wp.identity(n=3, dtype=wp.float64) - _skew(dth / wp.float64(2.0))
    for k in range(3):
        for j in range(3):
            G[6 + k, 6 + j] = Gs[k, j]
    P = G @ P @ wp.transpose(G)
    P = (P + wp.transpose(P)) / wp.float64(2.0)
    _store(out, STATE + 1, p, v, R, w, P)


class StepPlan:
    """The kernel's buffers (CPU: numpy views share them) and its recorded launch."""

    def __init__(self, rt, Rm_diag: np.ndarray):
        dev = rt.device
        f64 = wp.float64
        self.state = wp.zeros(STATE, dtype=f64, device=dev)
        self.Q = wp.zeros((12, 12), dtype=f64, device=dev)
        self.mR = wp.zeros(1, dtype=wp.mat33d, device=dev)
        self.mt = wp.zeros(1, dtype=wp.vec3d, device=dev)
        self.Rmd = wp.array(Rm_diag, dtype=f64, device=dev)
        self.dt = wp.zeros(1, dtype=f64, device=dev)
        self.out = wp.zeros(2 * STATE + 1, dtype=f64, device=dev)
        self.cmds = {flag: wp.launch(mekf_step, dim=1, device=dev, record_cmd=True,
                                     inputs=[self.state, self.Q, self.mR, self.mt, self.Rmd, self.dt, flag, self.out])
                     for flag in (0, 1)}
        self.s, self.q, self.r, self.t = self.state.numpy(), self.Q.numpy(), self.mR.numpy(), self.mt.numpy()
        self.d, self.o = self.dt.numpy(), self.out.numpy()
        self._q_of = None

    def run(self, p, v, R, w, P, Q, dt, meas):
        s = self.s
        s[0:3], s[3:6], s[6:15], s[15:18], s[18:] = p, v, R.ravel(), w, P.ravel()
        if self._q_of is not Q:
            self.q[...] = Q
            self._q_of = Q
        self.d[0] = dt
        if meas is not None:
            self.r[0], self.t[0] = meas
        self.cmds[meas is not None].launch()
        return self.o.copy()


def unpack(o: np.ndarray, at: int):
    """(p, v, R, w, P) from a state block of ``out``."""
    s = o[at:at + STATE]
    return s[0:3].copy(), s[3:6].copy(), s[6:15].reshape(3, 3).copy(), s[15:18].copy(), s[18:].reshape(12, 12).copy()
