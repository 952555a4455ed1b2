"""Taichi thresholds: separable integer box sums with replicated borders (package docstring)."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

from hpec.backends import import_taichi
from hpec.kernels import _taichi_host as host

ti = import_taichi()

_u8_2 = ti.types.ndarray(dtype=ti.u8, ndim=2)
_i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)


@ti.kernel
def _rows(img: _u8_2, rs: _i32_2, r: ti.i32):
    h, w = img.shape[0], img.shape[1]
    for y, x in ti.ndrange(h, w):
        s = 0
        for d in range(-r, r + 1):
            s += ti.cast(img[y, ti.min(ti.max(x + d, 0), w - 1)], ti.i32)
        rs[y, x] = s


@ti.kernel
def _adaptive(img: _u8_2, rs: _i32_2, out: _u8_2, r: ti.i32, ioffset: ti.i32):
    h, w = img.shape[0], img.shape[1]
    area = (2 * r + 1) * (2 * r + 1)
    for y, x in ti.ndrange(h, w):
        s = 0
        for d in range(-r, r + 1):
            s += rs[ti.min(ti.max(y + d, 0), h - 1), x]
        mean = (2 * s + area) // (2 * area)
        out[y, x] = ti.u8(1) if ti.cast(img[y, x], ti.i32) - mean <= -ioffset else ti.u8(0)


@ti.kernel
def _fixed(img: _u8_2, out: _u8_2, level: ti.i32):
    for y, x in img:
        out[y, x] = ti.u8(1) if ti.cast(img[y, x], ti.i32) <= level else ti.u8(0)


class ThresholdPlan:
    def __init__(self, rt, shape, method, block, ioffset, level):
        self.shape, self.method, self.r, self.ioffset, self.level = shape, method, block // 2, ioffset, level
        self.img = ti.ndarray(ti.u8, shape=shape)
        self.rs = ti.ndarray(ti.i32, shape=shape)
        self.out = ti.ndarray(ti.u8, shape=shape)

    def upload(self, img):
        if img.shape != self.shape:
            raise ValueError(f"image shape {img.shape} differs from the plan's {self.shape}")
        host.from_numpy(self.img, img)

    def run(self):
        if self.method == "adaptive":
            _rows(self.img, self.rs, self.r)
            _adaptive(self.img, self.rs, self.out, self.r, self.ioffset)
        else:
            _fixed(self.img, self.out, self.level)

    def fetch(self):
        return host.to_numpy(self.out)
