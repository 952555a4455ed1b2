"""The tracking pose (:func:`fiducial_nav.pose.estimate_pose` with ``warm``, the bias correction
and no second-minimum search) as one single-threaded Warp kernel, float64 throughout: the
predicted centroid bias (the markers' 512 outline points through the camera model), undistortion
of the four corrected centres, Haralick's iteration (absolute orientation by ``wp.svd3``) and the
Gauss-Newton refinement (6x6 normal equations by LU with partial pivoting, as LAPACK's ``gesv``),
the same operations in the same order as the numpy code, so the results agree to rounding
(~1e-12). A frame of the tracker pays one recorded launch (~2 us) instead of ~500 numpy calls.
"""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from fiducial_nav._math_warp import exp_so3 as _exp_so3
from fiducial_nav._math_warp import mat66d, pivot_row
from hpec.backends import import_warp

wp = import_warp()

vec6d = wp.types.vector(length=6, dtype=wp.float64)

# out[] layout
_R, _T, _ERR, _REPROJ, _ITER, _CONV, _FLAG = 0, 9, 12, 13, 14, 15, 16
OUT_SIZE = 17
FLAG_BEHIND = 1.0  # an outline point of the warm pose behind the camera (numpy's project raises)


@wp.func
def _distort(u: wp.float64, v: wp.float64, cam: wp.array(dtype=wp.float64)):
    k1, k2, p1, p2, k3 = cam[4], cam[5], cam[6], cam[7], cam[8]
    two = wp.float64(2.0)
    r2 = u * u + v * v
    radial = wp.float64(1.0) + r2 * (k1 + r2 * (k2 + r2 * k3))
    a1 = two * u * v
    a2 = r2 + two * u * u
    a3 = r2 + two * v * v
    return wp.vec2d(u * radial + p1 * a1 + p2 * a2, v * radial + p1 * a3 + p2 * a1)


@wp.func
def _pixel(X: wp.vec3d, cam: wp.array(dtype=wp.float64)):
    d = _distort(X[0] / X[2], X[1] / X[2], cam)
    return wp.vec2d(cam[0] * d[0] + cam[2], cam[1] * d[1] + cam[3])


@wp.func
def _xform(R: wp.mat33d, t: wp.vec3d, p: wp.vec3d):
    # numpy's p @ R.T + t, term by term
    return wp.vec3d(p[0] * R[0, 0] + p[1] * R[0, 1] + p[2] * R[0, 2] + t[0],
                    p[0] * R[1, 0] + p[1] * R[1, 1] + p[2] * R[1, 2] + t[1],
                    p[0] * R[2, 0] + p[1] * R[2, 1] + p[2] * R[2, 2] + t[2])


@wp.func
def _object_error(v: wp.array(dtype=wp.vec3d), P: wp.array(dtype=wp.vec3d), R: wp.mat33d, t: wp.vec3d):
    e = wp.float64(0.0)
    for i in range(4):
        X = _xform(R, t, P[i])
        perp = X - v[i] * wp.dot(X, v[i])
        e += wp.dot(perp, perp)
    return e


@wp.func
def _absolute_orientation(P: wp.array(dtype=wp.vec3d), Q: wp.array(dtype=wp.vec3d)):
    pc = wp.vec3d()
    qc = wp.vec3d()
    for i in range(4):
        pc += P[i]
        qc += Q[i]
    pc = pc / wp.float64(4.0)
    qc = qc / wp.float64(4.0)
    M = wp.mat33d()
    for i in range(4):
        M += wp.outer(Q[i] - qc, P[i] - pc)
    U = wp.mat33d()
    S = wp.vec3d()
    V = wp.mat33d()
    wp.svd3(M, U, S, V)
    # the rotation U diag(1, 1, det(U) det(V)) V^T: numpy's U @ Vt with Umeyama's fix
    # (svd3 sorts the singular values, largest first, as LAPACK does)
    s = wp.determinant(U) * wp.determinant(V)
    D = wp.identity(n=3, dtype=wp.float64)
    if s < wp.float64(0.0):
        D[2, 2] = wp.float64(-1.0)
    R = U @ D @ wp.transpose(V)
    return R, qc - R @ pc


@wp.kernel
def track_pose(centres: wp.array(dtype=wp.vec2d), cam: wp.array(dtype=wp.float64),
               P: wp.array(dtype=wp.vec3d), outline: wp.array(dtype=wp.vec3d), samples: int,
               warm_R: wp.array(dtype=wp.mat33d), warm_t: wp.array(dtype=wp.vec3d),
               max_iterations: int, tol: wp.float64, refine_steps: int,
               meas: wp.array(dtype=wp.vec2d), rays: wp.array(dtype=wp.vec3d), v: wp.array(dtype=wp.vec3d),
               Q: wp.array(dtype=wp.vec3d), d: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float64)):
    R0 = warm_R[0]
    t0 = warm_t[0]
    out[_FLAG] = wp.float64(0.0)
    one = wp.float64(1.0)
    # 1. the centroid bias predicted by the warm pose: outline centroids minus projected centres
    for m in range(4):
        A = wp.vec2d()  # outer, inner circle areas
        cxs = wp.vec2d()
        cys = wp.vec2d()
        for c in range(2):
            base = (m * 2 + c) * samples
            a_sum = wp.float64(0.0)
            cx_sum = wp.float64(0.0)
            cy_sum = wp.float64(0.0)
            X = _xform(R0, t0, outline[base])
            if X[2] <= wp.float64(0.0):
                out[_FLAG] = wp.float64(FLAG_BEHIND)
                return
            p0 = _pixel(X, cam)
            p = p0
            for k in range(samples):
                pn = p0
                if k + 1 < samples:
                    Xn = _xform(R0, t0, outline[base + k + 1])
                    if Xn[2] <= wp.float64(0.0):
                        out[_FLAG] = wp.float64(FLAG_BEHIND)
                        return
                    pn = _pixel(Xn, cam)
                cr = p[0] * pn[1] - pn[0] * p[1]
                a_sum += cr
                cx_sum += (p[0] + pn[0]) * cr
                cy_sum += (p[1] + pn[1]) * cr
                p = pn
            A[c] = a_sum / wp.float64(2.0)
            cxs[c] = cx_sum / (wp.float64(6.0) * A[c])
            cys[c] = cy_sum / (wp.float64(6.0) * A[c])
        ring = wp.vec2d((A[0] * cxs[0] - A[1] * cxs[1]) / (A[0] - A[1]),
                        (A[0] * cys[0] - A[1] * cys[1]) / (A[0] - A[1]))
        X = _xform(R0, t0, P[m])
        if X[2] <= wp.float64(0.0):
            out[_FLAG] = wp.float64(FLAG_BEHIND)
            return
        meas[m] = centres[m] - (ring - _pixel(X, cam))
    # 2. rays through the corrected centres (OpenCV's undistortion iteration, 100 passes or 1e-15)
    k1, k2, p1, p2, k3 = cam[4], cam[5], cam[6], cam[7], cam[8]
    two = wp.float64(2.0)
    xs = wp.vec4d()
    ys = wp.vec4d()
    xd = wp.vec4d()
    yd = wp.vec4d()
    for i in range(4):
        xd[i] = (meas[i][0] - cam[2]) / cam[0]
        yd[i] = (meas[i][1] - cam[3]) / cam[1]
        xs[i] = xd[i]
        ys[i] = yd[i]
    for it in range(100):
        step = wp.float64(0.0)
        for i in range(4):
            x = xs[i]
            y = ys[i]
            r2 = x * x + y * y
            icdist = one / (one + ((k3 * r2 + k2) * r2 + k1) * r2)
            dx = two * p1 * x * y + p2 * (r2 + two * x * x)
            dy = p1 * (r2 + two * y * y) + two * p2 * x * y
            xn = (xd[i] - dx) * icdist
            yn = (yd[i] - dy) * icdist
            step = wp.max(step, wp.max(wp.abs(xn - x), wp.abs(yn - y)))
            xs[i] = xn
            ys[i] = yn
        if step < wp.float64(1e-15):
            break
    for i in range(4):
        ray = wp.vec3d(xs[i], ys[i], one)
        rays[i] = ray / wp.length(ray)
        v[i] = rays[i] / wp.length(rays[i])  # haralick normalises its rays again
    # 3. Haralick's iteration from the warm pose
    dsum = wp.float64(0.0)
    for i in range(4):
        d[i] = wp.dot(_xform(R0, t0, P[i]), v[i])
        dsum += wp.abs(d[i])
    for i in range(4):
        if not (d[i] > wp.float64(0.0)):
            d[i] = dsum / wp.float64(4.0) + wp.float64(1e-9)
    prev = wp.float64(1e300)
    R = wp.identity(n=3, dtype=wp.float64)
    t = wp.vec3d()
    err = wp.float64(0.0)
    iters = max_iterations
    conv = int(0)
    for k in range(1, max_iterations + 1):
        for i in range(4):
            Q[i] = v[i] * d[i]
        R, t = _absolute_orientation(P, Q)
        for i in range(4):
            d[i] = wp.max(wp.dot(_xform(R, t, P[i]), v[i]), wp.float64(1e-9))
        err = _object_error(v, P, R, t)
        if err < wp.float64(1e-30) or (k > 1 and prev - err <= tol * prev):
            iters = k
            conv = 1
            break
        prev = err
    # 4. Gauss-Newton on the normalised image error
    for k in range(refine_steps):
        JtJ = mat66d()
        Jtr = vec6d()
        behind = int(0)
        for i in range(4):
            RP = wp.vec3d(P[i][0] * R[0, 0] + P[i][1] * R[0, 1] + P[i][2] * R[0, 2],
                          P[i][0] * R[1, 0] + P[i][1] * R[1, 1] + P[i][2] * R[1, 2],
                          P[i][0] * R[2, 0] + P[i][1] * R[2, 1] + P[i][2] * R[2, 2])
            X = RP + t
            if X[2] <= wp.float64(1e-9):
                behind = 1
            iz = one / X[2]
            u = X[0] * iz
            w = X[1] * iz
            nx = rays[i][0] / rays[i][2]
            ny = rays[i][1] / rays[i][2]
            qa = RP[0]
            qb = RP[1]
            qc = RP[2]
            ju = vec6d(-qb * u * iz, (qc + qa * u) * iz, -qb * iz, iz, wp.float64(0.0), -u * iz)
            jv = vec6d(-(qc + qb * w) * iz, qa * w * iz, qa * iz, wp.float64(0.0), iz, -w * iz)
            ru = u - nx
            rv = w - ny
            JtJ += wp.outer(ju, ju) + wp.outer(jv, jv)
            Jtr += ju * ru + jv * rv
        if behind == 1:
            break
        # LU with partial pivoting on [JtJ | -Jtr]
        A6 = JtJ
        b6 = -Jtr
        singular = int(0)
        for col in range(6):
            piv = pivot_row(A6, col)
            if A6[piv, col] == wp.float64(0.0):
                singular = 1
                break
            if piv != col:
                for j in range(6):
                    tmp = A6[col, j]
                    A6[col, j] = A6[piv, j]
                    A6[piv, j] = tmp
                tmpb = b6[col]
                b6[col] = b6[piv]
                b6[piv] = tmpb
            for r in range(col + 1, 6):
                f = A6[r, col] / A6[col, col]
                for j in range(col, 6):
                    A6[r, j] = A6[r, j] - f * A6[col, j]
                b6[r] = b6[r] - f * b6[col]
        if singular == 1:
            out[_FLAG] = wp.float64(2.0)
            break
        step6 = vec6d()
        for ii in range(6):
            r = 5 - ii
            s = b6[r]
            for j in range(r + 1, 6):
                s = s - A6[r, j] * step6[j]
            step6[r] = s / A6[r, r]
        R = _exp_so3(wp.vec3d(step6[0], step6[1], step6[2])) @ R
        t = t + wp.vec3d(step6[3], step6[4], step6[5])
        big = wp.float64(0.0)
        for j in range(6):
            big = wp.max(big, wp.abs(step6[j]))
        if big < wp.float64(1e-12):
            break
    if refine_steps > 0:
        err = _object_error(rays, P, R, t)
    # 5. image-space RMS against the corrected centres
    se = wp.float64(0.0)
    front = int(1)
    for i in range(4):
        X = _xform(R, t, P[i])
        if X[2] <= wp.float64(0.0):
            front = 0
        else:
            e = _pixel(X, cam) - meas[i]
            se += wp.dot(e, e)
    for r in range(3):
        for c in range(3):
            out[_R + 3 * r + c] = R[r, c]
    for j in range(3):
        out[_T + j] = t[j]
    out[_ERR] = err
    if front == 1:
        out[_REPROJ] = wp.sqrt(se / wp.float64(4.0))
    else:
        out[_REPROJ] = wp.float64(1e308) * wp.float64(10.0)
    out[_ITER] = wp.float64(iters)
    out[_CONV] = wp.float64(conv)


class TrackPosePlan:
    """Buffers for one camera and target, and the recorded launch (CPU: the arrays' numpy views
    share the kernel's memory, so a solve writes the inputs in place and relaunches)."""

    def __init__(self, rt, cam_params: np.ndarray, points: np.ndarray, outline: np.ndarray, samples: int,
                 max_iterations: int, tol: float, refine_steps: int):
        dev = rt.device
        f64 = wp.float64
        self.centres = wp.zeros(4, dtype=wp.vec2d, device=dev)
        self.cam = wp.array(cam_params, dtype=f64, device=dev)
        self.P = wp.array(points, dtype=wp.vec3d, device=dev)
        self.outline = wp.array(outline, dtype=wp.vec3d, device=dev)
        self.warm_R = wp.zeros(1, dtype=wp.mat33d, device=dev)
        self.warm_t = wp.zeros(1, dtype=wp.vec3d, device=dev)
        scratch = [wp.zeros(4, dtype=wp.vec2d, device=dev)] + [wp.zeros(4, dtype=wp.vec3d, device=dev) for _ in range(3)]
        self.d = wp.zeros(4, dtype=f64, device=dev)
        self.out = wp.zeros(OUT_SIZE, dtype=f64, device=dev)
        self._scratch = scratch
        self.cmd = wp.launch(track_pose, dim=1, device=dev, record_cmd=True,
                             inputs=[self.centres, self.cam, self.P, self.outline, int(samples), self.warm_R,
                                     self.warm_t, int(max_iterations), float(tol), int(refine_steps),
                                     *scratch, self.d, self.out])
        self.c_view = self.centres.numpy()  # (4, 2) views of the device memory (CPU)
        self.R_view = self.warm_R.numpy()
        self.t_view = self.warm_t.numpy()
        self.o_view = self.out.numpy()
        self.meas_view = scratch[0].numpy()

    def solve(self, centres, R, t):
        """(out vector, corrected centres) for (4, 2) pixel centres and the warm pose."""
        self.c_view[...] = centres
        self.R_view[0] = R
        self.t_view[0] = t
        self.cmd.launch()
        return self.o_view.copy(), self.meas_view.copy()
