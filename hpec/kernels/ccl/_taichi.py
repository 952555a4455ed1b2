"""Taichi labelling: min-index propagation with pointer jumping (see the package docstring)."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_taichi
from hpec.kernels import _taichi_host as host
from hpec.kernels.ccl import compact

ti = import_taichi()

_u8_2 = ti.types.ndarray(dtype=ti.u8, ndim=2)
_i32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
_i64_1 = ti.types.ndarray(dtype=ti.i64, ndim=1)
_i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)


@ti.kernel
def _init(mask: _u8_2, lab: _i32_1):
    h, w = mask.shape[0], mask.shape[1]
    for y, x in ti.ndrange(h, w):
        lab[y * w + x] = y * w + x if mask[y, x] != 0 else -1


@ti.kernel
def _propagate(mask: _u8_2, lab: _i32_1, conn8: ti.i32, changed: _i32_1):
    h, w = mask.shape[0], mask.shape[1]
    for y, x in ti.ndrange(h, w):
        p = y * w + x
        if mask[y, x] != 0:
            mine = lab[p]
            m = mine
            for dy, dx in ti.static(((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))):
                if ti.static(dy == 0 or dx == 0) or conn8 != 0:
                    yy, xx = y + dy, x + dx
                    if 0 <= yy < h and 0 <= xx < w:
                        if mask[yy, xx] != 0:
                            m = ti.min(m, lab[yy * w + xx])
            if m < mine:
                ti.atomic_min(lab[mine], m)  # hook the old root too
                ti.atomic_min(lab[p], m)
                changed[0] = 1


@ti.kernel
def _jump(mask: _u8_2, lab: _i32_1):
    h, w = mask.shape[0], mask.shape[1]
    for y, x in ti.ndrange(h, w):
        p = y * w + x
        if mask[y, x] != 0:
            r = lab[p]
            while lab[r] != r:
                r = lab[r]
            lab[p] = r


@ti.kernel
def _clear(area: _i32_1, box: _i32_2, sums: ti.types.ndarray(dtype=ti.i64, ndim=2), w: ti.i32, h: ti.i32):
    for i in range(area.shape[0]):
        area[i] = 0
        box[0, i] = w
        box[1, i] = h
        box[2, i] = -1
        box[3, i] = -1
        sums[0, i] = 0
        sums[1, i] = 0


@ti.kernel
def _stats(mask: _u8_2, lab: _i32_1, area: _i32_1, box: _i32_2, sums: ti.types.ndarray(dtype=ti.i64, ndim=2)):
    h, w = mask.shape[0], mask.shape[1]
    for y, x in ti.ndrange(h, w):
        r = h * w  # the background's slot
        if mask[y, x] != 0:
            r = lab[y * w + x]
        ti.atomic_add(area[r], 1)
        ti.atomic_min(box[0, r], x)
        ti.atomic_min(box[1, r], y)
        ti.atomic_max(box[2, r], x)
        ti.atomic_max(box[3, r], y)
        ti.atomic_add(sums[0, r], ti.cast(x, ti.i64))
        ti.atomic_add(sums[1, r], ti.cast(y, ti.i64))


@ti.kernel
def _relabel(mask: _u8_2, lab: _i32_1, lut: _i32_1, out: _i32_2):
    h, w = mask.shape[0], mask.shape[1]
    for y, x in ti.ndrange(h, w):
        v = 0
        if mask[y, x] != 0:
            v = lut[lab[y * w + x]]
        out[y, x] = v


class CCLPlan:
    def __init__(self, rt, shape, connectivity: int):
        h, w = shape
        self.shape, self.conn8 = shape, int(connectivity == 8)
        self.mask = ti.ndarray(ti.u8, shape=(h, w))
        self.lab = ti.ndarray(ti.i32, shape=h * w)
        self.changed = ti.ndarray(ti.i32, shape=1)
        self.area = ti.ndarray(ti.i32, shape=h * w + 1)
        self.box = ti.ndarray(ti.i32, shape=(4, h * w + 1))
        self.sums = ti.ndarray(ti.i64, shape=(2, h * w + 1))
        self.lut = ti.ndarray(ti.i32, shape=h * w + 1)
        self.out = ti.ndarray(ti.i32, shape=(h, w))
        self.iterations = 0
        self._zero = np.zeros(1, np.int32)

    def upload(self, mask: np.ndarray) -> None:
        if mask.shape != self.shape:
            raise ValueError(f"mask shape {mask.shape} differs from the plan's {self.shape}")
        host.from_numpy(self.mask, mask)

    def run(self) -> None:
        """Labels and per-root statistics on the device (the loop reads one flag a pass)."""
        h, w = self.shape
        _init(self.mask, self.lab)
        self.iterations = 0
        while True:
            host.from_numpy(self.changed, self._zero)
            _propagate(self.mask, self.lab, self.conn8, self.changed)
            _jump(self.mask, self.lab)
            self.iterations += 1
            if host.to_numpy(self.changed)[0] == 0:
                break
        _clear(self.area, self.box, self.sums, w, h)
        _stats(self.mask, self.lab, self.area, self.box, self.sums)

    def fetch(self):
        lut, stats, cent = compact(host.to_numpy(self.area), host.to_numpy(self.box), host.to_numpy(self.sums),
                                   self.shape)
        host.from_numpy(self.lut, lut)
        _relabel(self.mask, self.lab, self.lut, self.out)
        return stats.shape[0], host.to_numpy(self.out), stats, cent
