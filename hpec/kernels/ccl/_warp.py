"""Warp labelling: min-index propagation with pointer jumping (see the package docstring)."""
# No "from __future__ import annotations": the JIT reads kernel annotations as objects.

import numpy as np

from hpec.backends import import_warp
from hpec.kernels.ccl import compact

wp = import_warp()


@wp.kernel
def _init(mask: wp.array2d(dtype=wp.uint8), lab: wp.array(dtype=wp.int32)):
    y, x = wp.tid()
    w = mask.shape[1]
    p = y * w + x
    if mask[y, x] != wp.uint8(0):
        lab[p] = p
    else:
        lab[p] = -1


@wp.kernel
def _propagate(mask: wp.array2d(dtype=wp.uint8), lab: wp.array(dtype=wp.int32), conn8: int,
               changed: wp.array(dtype=wp.int32)):
    y, x = wp.tid()
    h = mask.shape[0]
    w = mask.shape[1]
    p = y * w + x
    if mask[y, x] == wp.uint8(0):
        return
    mine = lab[p]
    m = mine
    for dy in range(-1, 2):
        for dx in range(-1, 2):
            if (dy != 0 or dx != 0) and (conn8 != 0 or dy == 0 or dx == 0):
                yy = y + dy
                xx = x + dx
                if yy >= 0 and yy < h and xx >= 0 and xx < w:
                    if mask[yy, xx] != wp.uint8(0):
                        m = wp.min(m, lab[yy * w + xx])
    if m < mine:
        wp.atomic_min(lab, mine, m)  # hook the old root too
        wp.atomic_min(lab, p, m)
        changed[0] = 1


@wp.kernel
def _jump(mask: wp.array2d(dtype=wp.uint8), lab: wp.array(dtype=wp.int32)):
    y, x = wp.tid()
    w = mask.shape[1]
    p = y * w + x
    if mask[y, x] == wp.uint8(0):
        return
    r = lab[p]
    while lab[r] != r:
        r = lab[r]
    lab[p] = r


@wp.kernel
def _clear(area: wp.array(dtype=wp.int32), box: wp.array2d(dtype=wp.int32), sums: wp.array2d(dtype=wp.int64),
           w: int, h: int):
    i = wp.tid()
    area[i] = 0
    box[0, i] = w
    box[1, i] = h
    box[2, i] = -1
    box[3, i] = -1
    sums[0, i] = wp.int64(0)
    sums[1, i] = wp.int64(0)


@wp.kernel
def _stats(mask: wp.array2d(dtype=wp.uint8), lab: wp.array(dtype=wp.int32), area: wp.array(dtype=wp.int32),
           box: wp.array2d(dtype=wp.int32), sums: wp.array2d(dtype=wp.int64)):
    y, x = wp.tid()
    h = mask.shape[0]
    w = mask.shape[1]
    r = h * w  # the background's slot
    if mask[y, x] != wp.uint8(0):
        r = lab[y * w + x]
    wp.atomic_add(area, r, 1)
    wp.atomic_min(box, 0, r, x)
    wp.atomic_min(box, 1, r, y)
    wp.atomic_max(box, 2, r, x)
    wp.atomic_max(box, 3, r, y)
    wp.atomic_add(sums, 0, r, wp.int64(x))
    wp.atomic_add(sums, 1, r, wp.int64(y))


@wp.kernel
def _relabel(mask: wp.array2d(dtype=wp.uint8), lab: wp.array(dtype=wp.int32), lut: wp.array(dtype=wp.int32),
             out: wp.array2d(dtype=wp.int32)):
    y, x = wp.tid()
    w = mask.shape[1]
    if mask[y, x] != wp.uint8(0):
        out[y, x] = lut[lab[y * w + x]]
    else:
        out[y, x] = 0


class CCLPlan:
    def __init__(self, rt, shape, connectivity: int):
        h, w = shape
        dev = self.dev = rt.device
        self.shape, self.conn8 = shape, int(connectivity == 8)
        self.mask = wp.zeros((h, w), dtype=wp.uint8, device=dev)
        self.lab = wp.zeros(h * w, dtype=wp.int32, device=dev)
        self.changed = wp.zeros(1, dtype=wp.int32, device=dev)
        self.area = wp.zeros(h * w + 1, dtype=wp.int32, device=dev)
        self.box = wp.zeros((4, h * w + 1), dtype=wp.int32, device=dev)
        self.sums = wp.zeros((2, h * w + 1), dtype=wp.int64, device=dev)
        self.lut = wp.zeros(h * w + 1, dtype=wp.int32, device=dev)
        self.out = wp.zeros((h, w), dtype=wp.int32, device=dev)
        self.iterations = 0

    def upload(self, mask: np.ndarray) -> None:
        if mask.shape != self.shape:
            raise ValueError(f"mask shape {mask.shape} differs from the plan's {self.shape}")
        wp.copy(self.mask, wp.array(np.ascontiguousarray(mask, np.uint8), dtype=wp.uint8, device=self.dev))

    def run(self) -> None:
        """Labels and per-root statistics on the device (the loop reads one flag a pass)."""
        h, w = self.shape
        d = self.dev
        wp.launch(_init, dim=(h, w), inputs=[self.mask, self.lab], device=d)
        self.iterations = 0
        while True:
            self.changed.zero_()
            wp.launch(_propagate, dim=(h, w), inputs=[self.mask, self.lab, self.conn8, self.changed], device=d)
            wp.launch(_jump, dim=(h, w), inputs=[self.mask, self.lab], device=d)
            self.iterations += 1
            if int(self.changed.numpy()[0]) == 0:
                break
        wp.launch(_clear, dim=h * w + 1, inputs=[self.area, self.box, self.sums, w, h], device=d)
        wp.launch(_stats, dim=(h, w), inputs=[self.mask, self.lab, self.area, self.box, self.sums], device=d)

    def fetch(self):
        lut, stats, cent = compact(self.area.numpy(), self.box.numpy(), self.sums.numpy(), self.shape)
        wp.copy(self.lut, wp.array(lut, dtype=wp.int32, device=self.dev))
        wp.launch(_relabel, dim=self.shape, inputs=[self.mask, self.lab, self.lut, self.out], device=self.dev)
        return stats.shape[0], self.out.numpy(), stats, cent
