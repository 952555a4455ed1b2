"""Path planning on the occupancy grid: obstacles inflated by the robot's radius (from the exact
distance field), unknown space free, occupied or penalised by option, A* over 26 neighbours with
the Euclidean heuristic (scaled by the cheapest cell cost, so admissible), and the cost-to-go
field by the wavefront kernel (:mod:`hpec.kernels.wavefront`; the same edge weights)."""

from __future__ import annotations

import heapq
import math

import numpy as np

from hpec.kernels.wavefront import LENGTHS, OFFSETS, check_cell, check_costs

UNKNOWN, FREE, OCCUPIED = -1, 0, 1


def inflation_r2(resolution: float, robot_radius: float) -> int:
    """The largest squared voxel distance inside ``robot_radius`` (a cell exactly at the radius
    is inside)."""
    return int(math.floor((robot_radius / resolution) ** 2 * (1 + 1e-9)))


def unknown_cost(unknown: str = "penalised", penalty: float = 5.0) -> float:
    """An unknown cell's cost: 1 (``'free'``), ``penalty`` (``'penalised'``) or inf (``'occupied'``)."""
    if unknown not in ("free", "occupied", "penalised"):
        raise ValueError(f"unknown must be 'free', 'occupied' or 'penalised', got {unknown!r}")
    if not (isinstance(penalty, (int, float)) and penalty >= 1 and math.isfinite(penalty)):
        raise ValueError(f"penalty must be a finite number >= 1, got {penalty!r}")
    return {"free": 1.0, "penalised": float(penalty), "occupied": math.inf}[unknown]


def cost_grid(state, resolution: float, robot_radius: float = 0.0, *, unknown: str = "penalised",
              penalty: float = 5.0, backend: str = "numpy", device: str = "cpu", inflated=None) -> np.ndarray:
    """Cell costs from a state grid (-1 unknown, 0 free, 1 occupied): inf within ``robot_radius``
    of an occupied cell (and on unknown cells when ``unknown='occupied'``), ``penalty`` on
    unknown cells when ``'penalised'``, 1 elsewhere. ``inflated``: the cells within the radius,
    if already known (a bool grid of the state's shape, as the planner takes from the map's
    device: ``hpec.kernels.edt.within_mask``); else the exact EDT of the occupied cells on
    ``backend``."""
    from hpec.kernels.edt import squared_distance

    s = np.asarray(state)
    if s.ndim != 3 or s.size == 0 or not np.issubdtype(s.dtype, np.number) or s.min() < UNKNOWN \
            or s.max() > OCCUPIED or (s.dtype.kind == "f" and not np.array_equal(s, np.round(s))):
        raise ValueError("state must be a non-empty 3-D grid of -1 (unknown), 0 (free) and 1 (occupied)")
    uc = unknown_cost(unknown, penalty)  # checks both
    if not (resolution > 0 and robot_radius >= 0):
        raise ValueError("need resolution > 0 and robot_radius >= 0")
    c = np.ones(s.shape)
    if uc != 1.0:
        c[s == UNKNOWN] = uc
    if inflated is not None:
        m = np.asarray(inflated)
        if m.dtype != np.bool_ or m.shape != s.shape:
            raise ValueError(f"inflated must be a bool grid of the state's shape {s.shape}, got {m.dtype} {m.shape}")
        c[m] = np.inf
        return c
    occ = s == OCCUPIED
    if occ.any():
        c[squared_distance(occ, backend=backend, device=device) <= inflation_r2(resolution, robot_radius)] = np.inf
    return c


def astar(cost, start, goal) -> tuple[list[tuple[int, int, int]], float]:
    """(path of cells from start to goal, its cost); ValueError if unreachable."""
    c, g = check_costs(cost, goal)
    s = check_cell(start, c.shape)
    if not np.isfinite(c[s]):
        raise ValueError(f"start {s} lies in an obstacle (infinite cost)")
    cmin = float(c.min())  # the cheapest cell: finite, as the goal's is (inf sorts above every number)
    gv = np.array(g, float)

    def h(v):
        return cmin * math.dist(v, gv)

    best = {s: 0.0}
    parent = {s: None}
    heap = [(h(s), 0.0, s)]
    shape = c.shape
    offs = [tuple(int(x) for x in o) for o in OFFSETS]
    while heap:
        f, d, v = heapq.heappop(heap)
        if d > best.get(v, math.inf):
            continue
        if v == g:
            path = [v]
            while parent[path[-1]] is not None:
                path.append(parent[path[-1]])
            return path[::-1], d
        cv = c[v]
        for (i, j, k), ln in zip(offs, LENGTHS):
            u = (v[0] + i, v[1] + j, v[2] + k)
            if not (0 <= u[0] < shape[0] and 0 <= u[1] < shape[1] and 0 <= u[2] < shape[2]):
                continue
            cu = c[u]
            if not math.isfinite(cu):
                continue
            nd = d + ln * ((cv + cu) / 2)
            if nd < best.get(u, math.inf):
                best[u] = nd
                parent[u] = v
                heapq.heappush(heap, (nd + h(u), nd, u))
    raise ValueError(f"goal {g} is unreachable from {s}")


def path_cost(cost, path) -> float:
    c = np.asarray(cost, np.float64)
    total = 0.0
    for a, b in zip(path, path[1:]):
        step = np.subtract(b, a)
        if np.abs(step).max() != 1:
            raise ValueError(f"{a} -> {b} is not a 26-neighbour step")
        total += float(np.linalg.norm(step)) * (c[a] + c[b]) / 2
    return total
