"""Rotations: the skew matrix, SO(3)'s exponential and (principal) logarithm maps, and the test
the inputs' checks share."""

from __future__ import annotations

import math

import numpy as np


def is_rotation(R: np.ndarray, tol: float = 1e-6) -> bool:
    """True for a finite float 3x3 ``R`` that is orthonormal to ``tol`` with determinant +1."""
    return bool(np.abs(R @ R.T - np.eye(3)).max() <= tol and np.linalg.det(R) > 0)


def skew(w) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_so3(w) -> np.ndarray:
    w = np.asarray(w, np.float64)
    th = math.sqrt(float(w @ w))
    K = skew(w)
    if th < 1e-9:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + math.sin(th) / th * K + (1 - math.cos(th)) / th**2 * K @ K


def log_so3(R) -> np.ndarray:
    R = np.asarray(R, np.float64)
    c = min(1.0, max(-1.0, (np.trace(R) - 1) / 2))
    th = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-6:
        return 0.5 * v
    if th > math.pi - 1e-6:  # near pi: from the symmetric part
        A = (R + np.eye(3)) / 2
        i = int(np.argmax(np.diag(A)))
        axis = A[:, i] / math.sqrt(max(A[i, i], 1e-300))
        return th * axis * (1 if axis @ v >= 0 else -1)
    return th / (2 * math.sin(th)) * v
