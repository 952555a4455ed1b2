"""The reference: Dijkstra on the 26-connected grid graph (scipy.sparse.csgraph)."""

from __future__ import annotations

import numpy as np

from hpec.kernels.wavefront import LENGTHS, OFFSETS


def graph(c: np.ndarray):
    from scipy.sparse import coo_matrix

    shape = c.shape
    idx = np.arange(c.size).reshape(shape)
    rows, cols, vals = [], [], []
    for off, ln in zip(OFFSETS, LENGTHS):
        sl_a = tuple(slice(max(0, -o), shape[i] - max(0, o)) for i, o in enumerate(off))
        sl_b = tuple(slice(max(0, o), shape[i] - max(0, -o)) for i, o in enumerate(off))
        a, b = idx[sl_a].ravel(), idx[sl_b].ravel()
        w = ln * (c[sl_a].ravel() + c[sl_b].ravel()) / 2
        ok = np.isfinite(w)
        rows.append(a[ok])
        cols.append(b[ok])
        vals.append(w[ok])
    n = c.size
    return coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()


def cost_to_go(rt, c: np.ndarray, goal) -> np.ndarray:
    from scipy.sparse.csgraph import dijkstra

    g = np.ravel_multi_index(goal, c.shape)
    return dijkstra(graph(c), directed=True, indices=g).reshape(c.shape)  # edges are symmetric
