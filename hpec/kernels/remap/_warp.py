"""Warp remap (package docstring): a thread per output pixel."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels._warp_launch import Relauncher
from hpec.kernels.remap import host_image

wp = import_warp()


@wp.func
def _tap(img: wp.array2d(dtype=wp.uint8), y: int, x: int):
    v = float(0.0)
    if x >= 0 and x < img.shape[1] and y >= 0 and y < img.shape[0]:
        v = float(img[y, x])
    return v


@wp.func
def _fma(a: float, b: float, c: float):
    # float32 fma(a, b, c): the product and sum exact in float64, one rounding (package docstring)
    return wp.float32(wp.float64(a) * wp.float64(b) + wp.float64(c))


@wp.func
def _sample(img: wp.array2d(dtype=wp.uint8), x: float, y: float):
    fx = wp.floor(x)
    fy = wp.floor(y)
    a = x - fx
    b = y - fy
    x0 = int(fx)
    y0 = int(fy)
    p00 = _tap(img, y0, x0)
    p01 = _tap(img, y0, x0 + 1)
    p10 = _tap(img, y0 + 1, x0)
    p11 = _tap(img, y0 + 1, x0 + 1)
    r0 = _fma(a, p01 - p00, p00)
    r1 = _fma(a, p11 - p10, p10)
    v = _fma(b, r1 - r0, r0)
    return wp.clamp(int(wp.rint(wp.float64(v))), 0, 255)


@wp.kernel(enable_backward=False)
def _remap_u8(img: wp.array2d(dtype=wp.uint8), mx: wp.array2d(dtype=wp.float32), my: wp.array2d(dtype=wp.float32),
              out: wp.array2d(dtype=wp.uint8)):
    y, x = wp.tid()
    out[y, x] = wp.uint8(_sample(img, mx[y, x], my[y, x]))


@wp.kernel(enable_backward=False)
def _remap_i32(img: wp.array2d(dtype=wp.uint8), mx: wp.array2d(dtype=wp.float32), my: wp.array2d(dtype=wp.float32),
               out: wp.array2d(dtype=wp.int32)):
    y, x = wp.tid()
    out[y, x] = _sample(img, mx[y, x], my[y, x])


class RemapPlan:
    def __init__(self, rt, src_shape, mx, my):
        self.dev, self.src_shape, self.shape = rt.device, src_shape, mx.shape
        self.mx = wp.array(mx, dtype=wp.float32, device=self.dev)
        self.my = wp.array(my, dtype=wp.float32, device=self.dev)
        self.img = wp.zeros(src_shape, dtype=wp.uint8, device=self.dev)
        self.out = wp.zeros(mx.shape, dtype=wp.uint8, device=self.dev)
        self.launch = Relauncher().launch  # recorded once a plan (a frame's remaps relaunched)

    def upload(self, img):
        # straight from host memory, no device temporary: one freed by Warp (on the legacy default
        # stream) could be reused while a copy queued on a non-blocking stream still reads it
        wp.copy(self.img, wp.array(host_image(img, self.src_shape), dtype=wp.uint8, device="cpu", copy=False))

    def run(self, dst=None):
        if dst is None:
            self.launch(_remap_u8, self.shape, [self.img, self.mx, self.my, self.out], self.dev)
            return
        if not isinstance(dst, wp.array) or dst.dtype != wp.int32 or tuple(dst.shape) != self.shape:
            raise ValueError(f"dst must be an int32 {self.shape} Warp array, got {type(dst).__name__}")
        if wp.get_device(dst.device) != wp.get_device(self.dev):
            raise ValueError(f"dst is on {dst.device}, the plan on {self.dev}")
        self.launch(_remap_i32, self.shape, [self.img, self.mx, self.my, dst], self.dev)

    def fetch(self) -> np.ndarray:
        return self.out.numpy()
