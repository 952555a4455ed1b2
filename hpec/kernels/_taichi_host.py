"""Copies between Taichi ndarrays and numpy arrays on the CPU, by a kernel that reads or writes
the numpy array in place (Taichi passes a numpy argument to a CPU kernel without copying it).

Taichi 1.7's own ``to_numpy()`` / ``from_numpy()`` copy at ~0.4-0.5 GB/s (2.3-2.5 ms a MiB,
against 0.33-0.38 ms here; ~0.2 ms a call either way; 2-core VM): a 500x741 int16 disparity
took 5.0-5.4 ms to fetch, this module's row copy 0.7-1.1 ms, where OpenCV's StereoBM computes a
whole Middlebury pair in 6-18 ms.
On CUDA, and for ndarrays of vectors or matrices, the calls are Taichi's own (a GPU copy needs
the transfer anyway).

Also the kernels' compute graphs (``ti.graph``), built once a key and Taichi program, and the
test of whether the arch Taichi runs on is among those where a graph has been checked."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import TAICHI_CPU_TASK as TASK, import_taichi

ti = import_taichi()

ROWS_MAX = 4096  # at most this many rows: a row a block (see TASK); more: a plain loop over rows


@ti.kernel
def _rows(src: ti.types.ndarray(ndim=2), dst: ti.types.ndarray(ndim=2)):
    for t_ in range(src.shape[0] * TASK):  # a row a block (see TASK)
        if t_ % TASK == 0:
            y = t_ // TASK
            for x in range(src.shape[1]):
                dst[y, x] = src[y, x]


@ti.kernel
def _flat1(src: ti.types.ndarray(ndim=1), dst: ti.types.ndarray(ndim=1)):
    for i in range(src.shape[0]):
        dst[i] = src[i]


@ti.kernel
def _many_rows(src: ti.types.ndarray(ndim=2), dst: ti.types.ndarray(ndim=2)):
    for y in range(src.shape[0]):  # enough rows that Taichi's blocks of >= 512 fill every thread
        for x in range(src.shape[1]):
            dst[y, x] = src[y, x]


@ti.kernel
def _flat3(src: ti.types.ndarray(ndim=3), dst: ti.types.ndarray(ndim=3)):
    for i, j, k in ti.ndrange(src.shape[0], src.shape[1], src.shape[2]):
        dst[i, j, k] = src[i, j, k]


def arch_in(archs) -> bool:
    """Whether Taichi runs on one of ``archs`` (e.g. a module's GRAPH_CHECKED)."""
    return ti.lang.impl.current_cfg().arch in archs


def _on_cpu() -> bool:
    return arch_in((ti.x64, ti.arm64))


def program_id() -> int:
    """The running Taichi program: what a re-initialised Taichi changes (its kernels, buffers
    and graphs made before are of the old one)."""
    return id(ti.lang.impl.get_runtime().prog)


_GRAPHS: dict = {}


def compiled_graph(key, build):
    """``build()``'s result (a compiled compute graph, or a tuple holding one), made once for
    ``key`` and the running Taichi program: a re-initialised Taichi builds it again."""
    k = (key, program_id())
    got = _GRAPHS.get(k)
    if got is None:
        got = _GRAPHS[k] = build()
    return got


def _scalar(a) -> bool:
    return isinstance(a, ti.Ndarray) and not isinstance(a, (ti.VectorNdarray, ti.MatrixNdarray)) \
        and 1 <= len(a.shape) <= 3


def _copy(src, dst) -> None:
    shape = src.shape
    if len(shape) == 1:
        _flat1(src, dst)
    elif len(shape) == 2:
        (_rows if shape[0] <= ROWS_MAX else _many_rows)(src, dst)
    else:
        _flat3(src, dst)


def to_numpy(a) -> np.ndarray:
    """A numpy copy of the Taichi ndarray ``a`` (as ``a.to_numpy()``)."""
    if not (_on_cpu() and _scalar(a)):
        return a.to_numpy()
    out = np.empty(tuple(a.shape), ti.lang.util.to_numpy_type(a.dtype))
    if out.size:
        _copy(a, out)
    return out


def from_numpy(a, arr: np.ndarray) -> None:
    """Write the numpy array ``arr`` into the Taichi ndarray ``a`` (as ``a.from_numpy(arr)``:
    the shapes must match; ``arr`` is converted to ``a``'s dtype)."""
    if not _scalar(a):
        a.from_numpy(arr)
        return
    if tuple(arr.shape) != tuple(a.shape):
        raise ValueError(f"array of shape {tuple(a.shape)} expected, got {tuple(arr.shape)}")
    src = np.ascontiguousarray(arr, ti.lang.util.to_numpy_type(a.dtype))
    if not _on_cpu():
        a.from_numpy(src)
    elif src.size:
        _copy(src, a)
