"""The reference: OpenCV's adaptiveThreshold / a fixed level."""

from __future__ import annotations

import numpy as np


class ThresholdPlan:
    def __init__(self, rt, shape, method, block, ioffset, level):
        self.shape, self.method, self.block, self.ioffset, self.level = shape, method, block, ioffset, level
        self.img = self.out = None

    def upload(self, img):
        if img.shape != self.shape:
            raise ValueError(f"image shape {img.shape} differs from the plan's {self.shape}")
        self.img = np.ascontiguousarray(img, np.uint8)

    def run(self):
        import cv2

        if self.method == "adaptive":
            self.out = cv2.adaptiveThreshold(self.img, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV,
                                             self.block, float(self.ioffset))
        else:
            self.out = (self.img <= self.level).astype(np.uint8)

    def fetch(self):
        return self.out
