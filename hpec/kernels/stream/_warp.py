"""Warp STREAM kernels (CPU: one thread; CUDA).

The body runs on vec4 views (16-byte loads and stores) and a scalar kernel finishes the last
n % 4 elements. On an H200, scalar float32 access reached 2.9 TB/s on triad and vec4 3.7 TB/s,
level with PyTorch's fused add and cudaMemcpy (studies/results/gpu_stream_variants_h200.json).
"""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp

wp = import_warp()

_f32 = wp.array(dtype=wp.float32)
_v4 = wp.array(dtype=wp.vec4)


@wp.kernel
def _triad4(a: _v4, b: _v4, c: _v4, s: wp.float32):
    i = wp.tid()
    a[i] = b[i] + s * c[i]


@wp.kernel
def _copy4(a: _v4, b: _v4):
    i = wp.tid()
    a[i] = b[i]


@wp.kernel
def _triad_tail(a: _f32, b: _f32, c: _f32, s: wp.float32, offset: wp.int32):
    i = wp.tid() + offset
    a[i] = b[i] + s * c[i]


@wp.kernel
def _copy_tail(a: _f32, b: _f32, offset: wp.int32):
    i = wp.tid() + offset
    a[i] = b[i]


def _vec4_view(arr, m: int):
    """The first 4*m floats of ``arr`` as m vec4 (Warp allocations are at least 16-byte aligned)."""
    assert arr.ptr % 16 == 0, "warp allocation not 16-byte aligned"
    return wp.array(ptr=arr.ptr, shape=(m,), dtype=wp.vec4, device=arr.device, copy=False)


class StreamPlan:
    def __init__(self, rt, op: str, b: np.ndarray, c: np.ndarray, scalar: float):
        n = b.shape[0]
        dev = rt.device
        self.a = wp.array(np.full(n, np.nan, dtype=np.float32), dtype=wp.float32, device=dev)
        self.b = wp.array(b, dtype=wp.float32, device=dev)
        self.c = wp.array(c, dtype=wp.float32, device=dev)
        m, tail = divmod(n, 4)
        views = [_vec4_view(x, m) for x in (self.a, self.b, self.c)] if m else []
        s = float(scalar)
        if op == "triad":
            body, body_args = _triad4, views + [s]
            rest, rest_args = _triad_tail, [self.a, self.b, self.c, s, 4 * m]
        else:
            body, body_args = _copy4, views[:2]
            rest, rest_args = _copy_tail, [self.a, self.b, 4 * m]
        # Recorded launches keep argument packing out of the timed run().
        self._launches = []
        if m:
            self._launches.append(wp.launch(body, dim=m, inputs=body_args, device=dev, record_cmd=True))
        if tail:
            self._launches.append(wp.launch(rest, dim=tail, inputs=rest_args, device=dev, record_cmd=True))
        self._views = views  # the views do not own memory: keep them beside their owners

    def run(self) -> None:
        for launch in self._launches:
            launch.launch()

    def fetch(self) -> np.ndarray:
        return self.a.numpy()
