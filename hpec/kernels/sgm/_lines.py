"""Path lines (start pixels) shared by the Taichi and Warp aggregation kernels."""

from __future__ import annotations

import numpy as np


def path_starts(h: int, w: int, dy: int, dx: int) -> tuple[np.ndarray, np.ndarray]:
    """(ys, xs) int32 of every pixel whose predecessor along (dy, dx) lies outside the image.

    Each start begins one independent line that walks (y, x) += (dy, dx) until it leaves the
    image, so the lines of one direction can be aggregated in parallel.
    """
    starts = set()
    if dx != 0:
        x0 = 0 if dx > 0 else w - 1
        starts.update((y, x0) for y in range(h))
    if dy != 0:
        y0 = 0 if dy > 0 else h - 1
        starts.update((y0, x) for x in range(w))
    ys, xs = zip(*sorted(starts))
    return np.asarray(ys, np.int32), np.asarray(xs, np.int32)


def all_path_lines(h: int, w: int, paths) -> list[np.ndarray]:
    """Every line of every path direction in ``paths`` ((dy, dx) pairs) for one launch: int32
    columns (ys, xs, dys, dxs, path index), the lines of path 0 first."""
    starts = [(path_starts(h, w, dy, dx), dy, dx) for dy, dx in paths]
    return [np.concatenate(c).astype(np.int32) for c in zip(*[
        (ys, xs, np.full_like(ys, dy), np.full_like(ys, dx), np.full_like(ys, n))
        for n, ((ys, xs), dy, dx) in enumerate(starts)])]
