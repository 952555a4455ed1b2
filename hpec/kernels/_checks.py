"""Input checks shared by the kernels' public functions: errors say what was expected and what came."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def check_array(name: str, x: Any, *, dtype, ndim: int, finite: bool = True) -> np.ndarray:
    """Return ``x`` as a C-contiguous array after checking type, dtype, rank, emptiness, finiteness."""
    dtype = np.dtype(dtype)
    if not isinstance(x, np.ndarray):
        raise TypeError(f"{name} must be a numpy array of {dtype}, got {type(x).__name__}")
    if x.dtype != dtype:
        raise TypeError(f"{name} must have dtype {dtype}, got {x.dtype}")
    if x.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {x.shape}")
    if x.size == 0:
        raise ValueError(f"{name} must not be empty, got shape {x.shape}")
    if finite and dtype.kind == "f" and not np.isfinite(x).all():
        bad = int(np.count_nonzero(~np.isfinite(x)))
        raise ValueError(f"{name} must be finite, got {bad} NaN/inf value(s)")
    return np.ascontiguousarray(x)


def real_array(name: str, x: Any) -> np.ndarray:
    """``x`` as float64, after checking it holds real numbers (integers or floats): complex
    values would lose their imaginary part and strings or objects fail with numpy's message."""
    a = x if isinstance(x, np.ndarray) else np.asarray(x)
    if a.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be real numbers (integer or float), got {a.dtype}")
    return a.astype(np.float64, copy=False)


def finite_rows(x: np.ndarray) -> tuple[np.ndarray, int]:
    """(the rows of a float (N, K) array whose values are all finite, how many rows were dropped).
    No copy when every value is finite (one pass); else a column-wise test (a row reduction
    over a short axis is several times slower in numpy)."""
    if np.isfinite(x).all():
        return x, 0
    ok = np.ones(x.shape[0], bool)
    for k in range(x.shape[1]):
        ok &= np.isfinite(x[:, k])
    return x[ok], int(x.shape[0] - np.count_nonzero(ok))


def check_same_shape(**arrays: np.ndarray) -> None:
    shapes = {k: v.shape for k, v in arrays.items()}
    if len(set(shapes.values())) > 1:
        listed = " and ".join(f"{k} {s}" for k, s in shapes.items())
        raise ValueError(f"{', '.join(shapes)} must have the same shape, got {listed}")


def check_scalar(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(v).__name__}")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def check_count(name: str, v: Any, *, minimum: int = 1, maximum: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(v).__name__}")
    v = int(v)
    if v < minimum or (maximum is not None and v > maximum):
        hi = f" and <= {maximum}" if maximum is not None else ""
        raise ValueError(f"{name} must be >= {minimum}{hi}, got {v}")
    return v
