"""The reference: OpenCV's SAUF labelling (raster-order labels)."""

from __future__ import annotations

import numpy as np


class CCLPlan:
    def __init__(self, rt, shape, connectivity: int):
        self.shape, self.connectivity = shape, connectivity
        self.mask = None
        self.out = None

    def upload(self, mask: np.ndarray) -> None:
        if mask.shape != self.shape:
            raise ValueError(f"mask shape {mask.shape} differs from the plan's {self.shape}")
        self.mask = np.ascontiguousarray(mask, np.uint8)

    def run(self) -> None:
        import cv2

        self.out = cv2.connectedComponentsWithStatsWithAlgorithm(self.mask, self.connectivity, cv2.CV_32S,
                                                                  cv2.CCL_SAUF)

    def fetch(self):
        return self.out
