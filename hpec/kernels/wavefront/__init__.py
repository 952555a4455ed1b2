"""Cost-to-go (wavefront) on a 3-D cost grid, 26-connected: ``d[v] = min_u d[u] + w(u, v)`` with
``w(u, v) = |v - u| (c[u] + c[v]) / 2`` (step length in voxels times the mean cell cost; cells of
infinite cost are walls), ``d = 0`` at the goal. numpy runs Dijkstra (scipy.sparse.csgraph, the
reference); Taichi and Warp relax every cell in parallel (Bellman-Ford sweeps, Jacobi style)
until nothing changes, the same fixed point.

:func:`route` plans with it: the field from the goal, then the path walked down it from the
start, each step to the neighbour ``u`` of least ``d[u] + w(u, v)`` (ties: the first in
:data:`OFFSETS` order), on the device by one thread, the path read back. Its sweeps stop as
soon as the start's cost is final, not when the whole field is: a sweep changes a cell only
through a neighbour that changed in the sweep before, so every value written after sweep ``k``
exceeds ``m_k``, the least value sweep ``k`` changed; once ``m_k >= d_k[start]``, the start (and
every cell on its shortest paths, whose costs are lower) is settled. The check reads two
numbers back every ``check_every`` sweeps, and sweep ``k`` relaxes only the cells within ``k`` of
the goal (:func:`sweep_box`). The path's cost is the start's field value: the
same optimum as A* (:func:`hpec.slam.plan.astar`), summed from the goal instead of the start
(equal to ~1e-15 relative); where several paths tie, the two may take different ones.
:func:`route_on_masks` builds the planner's costs on the device from the occupancy map's
masks (:meth:`hpec.ogrid.OccupancyGrid.device_masks`, :func:`hpec.kernels.edt.within_mask`), so
the planning box never crosses to the host."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hpec import backends
from hpec.kernels._bench import backend_module

OFFSETS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)])
LENGTHS = np.linalg.norm(OFFSETS, axis=1)
WALL, WALL_BELOW = 1e301, 1e300  # a wall's cost (and an unreached cell's field) on the device; what counts as one
NO_START = (-1, -1, -1)  # sweep until nothing changes (the whole field)


def check_costs(cost, goal) -> tuple[np.ndarray, tuple]:
    c = np.asarray(cost, np.float64)
    if c.ndim != 3 or c.size == 0:
        raise ValueError(f"cost must be a non-empty 3-D grid, got shape {c.shape}")
    if np.isnan(c).any() or (c <= 0).any():
        raise ValueError("cell costs must be positive (inf for walls), not NaN or <= 0")
    g = check_cell(goal, c.shape, "goal")
    if not np.isfinite(c[g]):
        raise ValueError(f"goal {g} lies in a wall (infinite cost)")
    return np.ascontiguousarray(c), g


def cost_to_go(cost, goal, *, backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    """float64 grid of the cost from each cell to ``goal`` (inf where unreachable)."""
    c, g = check_costs(cost, goal)
    rt = backends.get_runtime(backend, device)
    mod = backend_module(__name__, rt.backend)
    if rt.backend == "numpy":
        return mod.cost_to_go(rt, c, g)
    d = backends.to_host(sweep(rt, mod, mod.upload_costs(rt, c), g, NO_START, 8)[0])
    return np.where(d > WALL_BELOW, np.inf, d)


def sweep(rt, mod, C, goal, start, check_every: int):
    """Relax from ``goal`` on backend module ``mod`` until ``start``'s cost is final (start
    NO_START: until nothing changes): (field on the device, sweeps run, start's cost or WALL).
    Both buffers start seeded, as a sweep writes only the cells it can reach (:func:`sweep_box`)."""
    a, b = mod.seeded(rt, C.shape, goal), mod.seeded(rt, C.shape, goal)
    chk = mod.check_pair(rt)
    run = mod.Sweeper(rt, C, a, b, chk, start, goal)
    sweeps, limit = 0, sweep_limit(C.shape, check_every)
    while True:
        mod.reset_pair(chk)
        run.run(sweeps, check_every)
        sweeps += check_every
        low, st = (float(v) for v in backends.to_host(chk))
        if settled(low, st, start, sweeps, limit):
            return run.a, sweeps, st


@dataclass
class Route:
    path: np.ndarray  # (n, 3) int cells, the start first, the goal last
    cost: float
    sweeps: int  # relaxation sweeps run (0: Dijkstra on the host)


def route(cost, start, goal, *, backend: str = "numpy", device: str = "cpu", check_every: int = 8) -> Route:
    """Least-cost 26-connected path from ``start`` to ``goal`` on a host cost grid (see the
    module docstring); ValueError when unreachable, or start or goal in a wall."""
    c, g = check_costs(cost, goal)
    s = check_cell(start, c.shape)
    _check_every(check_every)
    rt = backends.get_runtime(backend, device)
    mod = backend_module(__name__, rt.backend)
    if rt.backend == "numpy":
        check_route(np.array([c[s], c[g]]), s, g)
        d = mod.cost_to_go(rt, c, g)  # Dijkstra
        if not np.isfinite(d[s]):
            raise ValueError(f"goal {g} is unreachable from {s}")
        return Route(_descend_host(c, d, s, g), float(d[s]), 0)
    return _route(rt, mod, mod.upload_costs(rt, c), s, g, float(c.min()), check_every)


def route_on_masks(known, wall, mask_shape, offset, shape, start, goal, *, unknown_cost: float, backend: str,
                   device: str = "cpu", check_every: int = 8) -> Route:
    """:func:`route` on the planner's costs built on the device: a grid of ``shape`` whose cells
    cost ``unknown_cost`` (>= 1, or inf: walls), except within the two device masks of
    ``mask_shape`` placed at ``offset`` (uint8, as ``OccupancyGrid.device_masks`` gives them):
    walls where ``wall`` is set (the inflated obstacles), 1 where ``known`` is."""
    shape = tuple(int(v) for v in shape)
    mask_shape = tuple(int(v) for v in mask_shape)
    off = tuple(int(v) for v in offset)
    if len(shape) != 3 or min(shape) < 1 or len(mask_shape) != 3 or min(mask_shape) < 1 or len(off) != 3:
        raise ValueError(f"need 3-D shapes of at least one cell, got grid {shape} and masks {mask_shape}")
    if any(o < 0 or o + m > n for o, m, n in zip(off, mask_shape, shape)):
        raise ValueError(f"the masks {mask_shape} at {off} do not fit in the grid {shape}")
    if not (unknown_cost >= 1):
        raise ValueError(f"unknown_cost must be >= 1 (inf: walls), got {unknown_cost!r}")
    s, g = check_cell(start, shape), check_cell(goal, shape, "goal")
    _check_every(check_every)
    rt = backends.get_runtime(backend, device)
    if rt.backend == "numpy":
        raise ValueError("route_on_masks takes device masks: use route() with numpy")
    mod = backend_module(__name__, rt.backend)
    C = mod.mask_costs(rt, known, wall, mask_shape, off, shape, min(float(unknown_cost), WALL))
    return _route(rt, mod, C, s, g, 1.0, check_every)


def _route(rt, mod, C, s, g, cmin: float, check_every: int) -> Route:
    check_route(mod.ends(rt, C, s, g), s, g)
    d, sweeps, cost = sweep(rt, mod, C, g, s, check_every)
    if cost >= WALL_BELOW:
        raise ValueError(f"goal {g} is unreachable from {s}")
    rows = int(cost / cmin) + 2  # each step costs at least the cheapest cell
    path, status = mod.descend(rt, C, d, s, g, rows)
    if status != 0:
        raise RuntimeError(f"the walk down the cost-to-go field from {s} stopped at {tuple(path[-1])} "
                           f"({'no lower neighbour' if status == 1 else 'longer than the cost allows'}): a bug")
    return Route(np.asarray(path, np.int64), cost, sweeps)


def _descend_host(c, d, s, g) -> np.ndarray:
    """The device walk's rule on the host (numpy's route)."""
    path, v = [s], s
    for _ in range(c.size):
        if v == g:
            return np.array(path, np.int64)
        best, at = np.inf, None
        for off, ln in zip(OFFSETS, LENGTHS):
            u = tuple(int(a + o) for a, o in zip(v, off))
            if all(0 <= u[i] < c.shape[i] for i in range(3)) and np.isfinite(c[u]) and np.isfinite(d[u]):
                cand = d[u] + ln * ((c[u] + c[v]) / 2)
                if cand < best:
                    best, at = cand, u
        if at is None or not d[at] < d[v]:
            break
        path.append(at)
        v = at
    raise RuntimeError(f"the walk down the cost-to-go field from {s} stopped at {v}: a bug")


def check_route(ends, s, g) -> None:
    """ValueError when the start or the goal cell (costs ``ends``) is a wall."""
    if not ends[1] < WALL_BELOW:
        raise ValueError(f"goal {g} lies in a wall (infinite cost)")
    if not ends[0] < WALL_BELOW:
        raise ValueError(f"start {s} lies in an obstacle (infinite cost)")


def settled(low: float, at_start: float, start, sweeps: int, limit: int) -> bool:
    """After a check: nothing changed in the last sweep, or the start's cost is final."""
    if low >= WALL_BELOW or (start != NO_START and at_start < WALL_BELOW and low >= at_start):
        return True
    if sweeps >= limit:
        raise RuntimeError(f"the wavefront did not settle in {sweeps} sweeps: a bug")
    return False


def sweep_box(shape, goal, k: int) -> tuple[tuple, tuple]:
    """(low corner, shape) of the cells sweep ``k`` (1, 2, ...) can change: within ``k`` cells
    (Chebyshev) of the goal, as a sweep moves a value one cell at most. Cells beyond are still
    unreached in both buffers, so relaxing only this box gives the whole grid's sweep, bit for bit,
    on (2k + 1)³ cells instead of all (on the EuRoC boxes: 2.4 M cell updates for 32 sweeps
    instead of 39 M)."""
    lo = tuple(max(0, int(g) - k) for g in goal)
    hi = tuple(min(int(n), int(g) + k + 1) for g, n in zip(goal, shape))
    return lo, tuple(h - l for l, h in zip(lo, hi))


def sweep_limit(shape, check_every: int) -> int:
    """More sweeps than Jacobi relaxation can need (a shortest path visits each cell once)."""
    return int(np.prod(shape)) + 2 * check_every


def check_cell(cell, shape, name: str = "start") -> tuple:
    """``cell`` as a tuple of 3 ints: three whole numbers (ints, or floats with no fraction)
    inside a grid of ``shape``; TypeError / ValueError naming ``name`` otherwise."""
    try:
        v = list(cell)
    except TypeError:
        raise TypeError(f"{name} must be 3 whole numbers (grid indices), got {cell!r}") from None
    if len(v) != 3 or any(isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) for x in v):
        raise TypeError(f"{name} must be 3 whole numbers (grid indices), got {cell!r}")
    if any(not (math.isfinite(x) and float(x).is_integer()) for x in v):
        raise ValueError(f"{name} {cell!r} must be whole grid indices")
    s = tuple(int(x) for x in v)
    if any(not 0 <= s[i] < shape[i] for i in range(3)):
        raise ValueError(f"{name} {cell!r} outside the grid {tuple(shape)}")
    return s


def _check_every(k) -> None:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"check_every must be a positive integer (sweeps), got {k!r}")
