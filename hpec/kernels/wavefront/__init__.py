"""Cost-to-go (wavefront) on a 3-D cost grid, 26-connected: ``d[v] = min_u d[u] + w(u, v)`` with
``w(u, v) = |v - u| (c[u] + c[v]) / 2`` (step length in voxels times the mean cell cost; cells of
infinite cost are walls), ``d = 0`` at the goal. numpy runs Dijkstra (scipy.sparse.csgraph, the
reference); Taichi and Warp relax every cell in parallel (Bellman-Ford sweeps, Jacobi style)
until nothing changes, the same fixed point."""

from __future__ import annotations

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module

OFFSETS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)])
LENGTHS = np.linalg.norm(OFFSETS, axis=1)


def check_costs(cost, goal) -> tuple[np.ndarray, tuple]:
    c = np.asarray(cost, np.float64)
    if c.ndim != 3 or c.size == 0:
        raise ValueError(f"cost must be a non-empty 3-D grid, got shape {c.shape}")
    if np.isnan(c).any() or (c <= 0).any():
        raise ValueError("cell costs must be positive (inf for walls), not NaN or <= 0")
    g = tuple(int(v) for v in goal)
    if len(g) != 3 or any(not 0 <= g[i] < c.shape[i] for i in range(3)):
        raise ValueError(f"goal {goal!r} outside the grid {c.shape}")
    if not np.isfinite(c[g]):
        raise ValueError(f"goal {g} lies in a wall (infinite cost)")
    return np.ascontiguousarray(c), g


def cost_to_go(cost, goal, *, backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    """float64 grid of the cost from each cell to ``goal`` (inf where unreachable)."""
    c, g = check_costs(cost, goal)
    rt = backends.get_runtime(backend, device)
    return backend_module(__name__, rt.backend).cost_to_go(rt, c, g)
