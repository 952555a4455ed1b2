"""Taichi remap (package docstring): a thread per output pixel."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels import _taichi_host as host
from hpec.kernels.remap import host_image

ti = import_taichi()


@ti.func
def _tap(img: ti.template(), y, x):
    v = ti.cast(0.0, ti.f32)
    if 0 <= x < img.shape[1] and 0 <= y < img.shape[0]:
        v = ti.cast(img[y, x], ti.f32)
    return v


@ti.func
def _fma(a, b, c):
    # float32 fma(a, b, c): the product and sum exact in float64, one rounding (package docstring)
    return ti.cast(ti.cast(a, ti.f64) * ti.cast(b, ti.f64) + ti.cast(c, ti.f64), ti.f32)


@ti.func
def _rint(v):
    # round half to even, in float64 (exact for 0 <= v < 2^52)
    r = ti.floor(v + 0.5)
    if r - v == 0.5 and ti.cast(r, ti.i64) % 2 != 0:
        r -= 1.0
    return r


@ti.func
def _sample(img: ti.template(), x, y):
    fx = ti.floor(x)
    fy = ti.floor(y)
    a = x - fx
    b = y - fy
    x0 = ti.cast(fx, ti.i32)
    y0 = ti.cast(fy, ti.i32)
    p00 = _tap(img, y0, x0)
    p01 = _tap(img, y0, x0 + 1)
    p10 = _tap(img, y0 + 1, x0)
    p11 = _tap(img, y0 + 1, x0 + 1)
    r0 = _fma(a, p01 - p00, p00)
    r1 = _fma(a, p11 - p10, p10)
    v = _fma(b, r1 - r0, r0)
    return ti.min(ti.max(ti.cast(_rint(ti.cast(v, ti.f64)), ti.i32), 0), 255)


@ti.kernel
def _remap_u8(img: ti.types.ndarray(dtype=ti.u8, ndim=2), mx: ti.types.ndarray(dtype=ti.f32, ndim=2),
              my: ti.types.ndarray(dtype=ti.f32, ndim=2), out: ti.types.ndarray(dtype=ti.u8, ndim=2)):
    for y, x in ti.ndrange(out.shape[0], out.shape[1]):
        out[y, x] = ti.cast(_sample(img, mx[y, x], my[y, x]), ti.u8)


@ti.kernel
def _remap_i32(img: ti.types.ndarray(dtype=ti.u8, ndim=2), mx: ti.types.ndarray(dtype=ti.f32, ndim=2),
               my: ti.types.ndarray(dtype=ti.f32, ndim=2), out: ti.types.ndarray(dtype=ti.i32, ndim=2)):
    for y, x in ti.ndrange(out.shape[0], out.shape[1]):
        out[y, x] = _sample(img, mx[y, x], my[y, x])


class RemapPlan:
    def __init__(self, rt, src_shape, mx, my):
        self.src_shape, self.shape = src_shape, mx.shape
        self.mx, self.my = ti.ndarray(ti.f32, shape=mx.shape), ti.ndarray(ti.f32, shape=my.shape)
        host.from_numpy(self.mx, mx)
        host.from_numpy(self.my, my)
        self.img = ti.ndarray(ti.u8, shape=src_shape)
        self.out = ti.ndarray(ti.u8, shape=mx.shape)

    def upload(self, img):
        host.from_numpy(self.img, host_image(img, self.src_shape))

    def run(self, dst=None):
        if dst is None:
            _remap_u8(self.img, self.mx, self.my, self.out)
            return
        from taichi.lang._ndarray import Ndarray

        if not isinstance(dst, Ndarray) or dst.dtype != ti.i32 or tuple(dst.shape) != self.shape:
            raise ValueError(f"dst must be an int32 {self.shape} Taichi ndarray, got {type(dst).__name__}")
        _remap_i32(self.img, self.mx, self.my, dst)

    def fetch(self) -> np.ndarray:
        return host.to_numpy(self.out)
