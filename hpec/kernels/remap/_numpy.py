"""The reference: OpenCV's remap itself (package docstring)."""

from __future__ import annotations

import numpy as np

from hpec.kernels.remap import host_image


class RemapPlan:
    def __init__(self, rt, src_shape, mx, my):
        self.src_shape, self.mx, self.my = src_shape, mx, my
        self.img = np.zeros(src_shape, np.uint8)
        self.out = np.zeros(mx.shape, np.uint8)

    def upload(self, img):
        self.img = host_image(img, self.src_shape)

    def run(self, dst=None):
        import cv2

        self.out = cv2.remap(self.img, self.mx, self.my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                             borderValue=0)
        if dst is not None:
            if not isinstance(dst, np.ndarray) or dst.shape != self.out.shape:
                raise ValueError(f"dst must be a {self.out.shape} host array, got {type(dst).__name__}")
            dst[...] = self.out

    def fetch(self) -> np.ndarray:
        return self.out.copy()
