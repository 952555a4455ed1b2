"""Warp thresholds: separable integer box sums with replicated borders (package docstring)."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp

wp = import_warp()


@wp.kernel
def _rows(img: wp.array2d(dtype=wp.uint8), rs: wp.array2d(dtype=wp.int32), r: int):
    y, x = wp.tid()
    w = img.shape[1]
    s = int(0)
    for d in range(-r, r + 1):
        s += int(img[y, wp.min(wp.max(x + d, 0), w - 1)])
    rs[y, x] = s


@wp.kernel
def _adaptive(img: wp.array2d(dtype=wp.uint8), rs: wp.array2d(dtype=wp.int32), out: wp.array2d(dtype=wp.uint8),
              r: int, ioffset: int):
    y, x = wp.tid()
    h = img.shape[0]
    area = (2 * r + 1) * (2 * r + 1)
    s = int(0)
    for d in range(-r, r + 1):
        s += rs[wp.min(wp.max(y + d, 0), h - 1), x]
    mean = (2 * s + area) // (2 * area)
    if int(img[y, x]) - mean <= -ioffset:
        out[y, x] = wp.uint8(1)
    else:
        out[y, x] = wp.uint8(0)


@wp.kernel
def _fixed(img: wp.array2d(dtype=wp.uint8), out: wp.array2d(dtype=wp.uint8), level: int):
    y, x = wp.tid()
    if int(img[y, x]) <= level:
        out[y, x] = wp.uint8(1)
    else:
        out[y, x] = wp.uint8(0)


class ThresholdPlan:
    def __init__(self, rt, shape, method, block, ioffset, level):
        self.dev = rt.device
        self.shape, self.method, self.r, self.ioffset, self.level = shape, method, block // 2, ioffset, level
        self.img = wp.zeros(shape, dtype=wp.uint8, device=self.dev)
        self.rs = wp.zeros(shape, dtype=wp.int32, device=self.dev)
        self.out = wp.zeros(shape, dtype=wp.uint8, device=self.dev)

    def upload(self, img):
        if img.shape != self.shape:
            raise ValueError(f"image shape {img.shape} differs from the plan's {self.shape}")
        wp.copy(self.img, wp.array(np.ascontiguousarray(img, np.uint8), dtype=wp.uint8, device=self.dev))

    def run(self):
        d = self.dev
        if self.method == "adaptive":
            wp.launch(_rows, dim=self.shape, inputs=[self.img, self.rs, self.r], device=d)
            wp.launch(_adaptive, dim=self.shape, inputs=[self.img, self.rs, self.out, self.r, self.ioffset], device=d)
        else:
            wp.launch(_fixed, dim=self.shape, inputs=[self.img, self.out, self.level], device=d)

    def fetch(self):
        return self.out.numpy()
