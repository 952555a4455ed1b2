"""Connected-component labelling with statistics, as ``cv2.connectedComponentsWithStats``.

``components(mask, connectivity=8, backend=..., device=...)`` returns ``(n, labels, stats,
centroids)`` exactly as OpenCV's call with the SAUF (Wu) algorithm returns them: ``labels`` int32
(H, W), 0 for background, components numbered in the raster order of their first pixel; ``stats``
int32 (n, 5) rows ``[left, top, width, height, area]`` (row 0 the background);
``centroids`` float64 (n, 2). (OpenCV's default 8-connected algorithm, Spaghetti, numbers the
same components in another order: same sets, other labels.)

The numpy backend is OpenCV itself (the reference). Taichi and Warp label by min-index
propagation with pointer jumping: every foreground pixel starts with its own linear index,
takes the smallest label among its neighbours (hooking its old root to it), and roots are
followed until nothing changes; each component ends labelled with the index of its first pixel
in raster order, which fixes the numbering. Statistics are accumulated by atomics per root
(int64 coordinate sums), then compacted on the host; centroids are the sums divided by the area
in float64, as OpenCV computes them.
"""

from __future__ import annotations

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module

CONNECTIVITIES = (4, 8)


def check_mask(mask) -> np.ndarray:
    m = np.asarray(mask)
    if m.dtype == np.bool_:
        m = m.astype(np.uint8)
    if m.dtype != np.uint8:
        raise TypeError(f"mask must be uint8 or bool (nonzero = foreground), got {m.dtype}")
    if m.ndim != 2:
        raise ValueError(f"mask must be 2-D (H, W), got shape {m.shape}")
    if m.size == 0:
        raise ValueError("mask is empty")
    if m.size >= 2**31 - 1:
        raise ValueError(f"mask of {m.size} pixels: at most 2**31 - 2 supported (int32 labels)")
    return np.ascontiguousarray((m != 0).astype(np.uint8))


def check_connectivity(c) -> int:
    if isinstance(c, bool) or c not in CONNECTIVITIES:
        raise ValueError(f"connectivity must be 4 or 8, got {c!r}")
    return int(c)


def compact(root_area, root_box, root_sum, shape):
    """(lut, stats, centroids) from per-root accumulators indexed by linear pixel index (the
    last slot, index H*W, is the background): lut maps root index -> label."""
    h, w = shape
    roots = np.flatnonzero(root_area[: h * w] > 0)
    n = roots.size + 1
    lut = np.zeros(h * w + 1, np.int32)
    lut[roots] = np.arange(1, n, dtype=np.int32)
    idx = np.concatenate([[h * w], roots])
    area = root_area[idx].astype(np.int64)
    x0, y0, x1, y1 = (root_box[k][idx].astype(np.int64) for k in range(4))
    stats = np.stack([x0, y0, x1 - x0 + 1, y1 - y0 + 1, area], axis=1).astype(np.int32)
    with np.errstate(invalid="ignore", divide="ignore"):
        cent = np.stack([root_sum[0][idx] / area, root_sum[1][idx] / area], axis=1).astype(np.float64)
    if area[0] == 0:  # no background pixel: OpenCV's row 0 reads like this
        stats[0] = [-1, 2**31 - 1, 0, 0, 0]
        cent[0] = np.nan
    return lut, stats, cent


def plan(shape, connectivity: int = 8, *, backend: str = "numpy", device: str = "cpu"):
    """A reusable plan: ``upload(mask)``, ``run()``, ``fetch()`` -> (n, labels, stats, centroids)."""
    rt = backends.get_runtime(backend, device)
    h, w = (int(v) for v in shape)
    if h < 1 or w < 1:
        raise ValueError(f"shape must be positive, got {shape}")
    return backend_module(__name__, rt.backend).CCLPlan(rt, (h, w), check_connectivity(connectivity))


def components(mask, connectivity: int = 8, *, backend: str = "numpy", device: str = "cpu"):
    """See the module docstring."""
    m = check_mask(mask)
    p = plan(m.shape, connectivity, backend=backend, device=device)
    p.upload(m)
    p.run()
    return p.fetch()
