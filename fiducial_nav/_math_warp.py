"""Small float64 helpers for the compiled pose and filter kernels: :mod:`fiducial_nav.so3`'s skew
matrix and exponential map (the same operations as the numpy code) and the pivot search of a 6x6
elimination."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

from hpec.backends import import_warp

wp = import_warp()


@wp.func
def skew(w: wp.vec3d):
    z = wp.float64(0.0)
    return wp.mat33d(z, -w[2], w[1], w[2], z, -w[0], -w[1], w[0], z)


@wp.func
def exp_so3(w: wp.vec3d):
    th = wp.sqrt(wp.dot(w, w))
    K = skew(w)
    I = wp.identity(n=3, dtype=wp.float64)
    if th < wp.float64(1e-9):
        return I + K + wp.float64(0.5) * (K @ K)
    return I + (wp.sin(th) / th) * K + ((wp.float64(1.0) - wp.cos(th)) / (th * th)) * (K @ K)


mat66d = wp.types.matrix(shape=(6, 6), dtype=wp.float64)


@wp.func
def pivot_row(A: mat66d, col: int):
    """The row at or below ``col`` with the largest |A[row, col]| (the first of equals), as
    LAPACK's partial pivoting picks it."""
    piv = col
    best = wp.abs(A[col, col])
    for r in range(col + 1, 6):
        if wp.abs(A[r, col]) > best:
            best = wp.abs(A[r, col])
            piv = r
    return piv
