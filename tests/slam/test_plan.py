"""Planning: inflation by the distance field, A* against Dijkstra, the wavefront on every backend."""

import numpy as np
import pytest

from hpec.kernels.wavefront import cost_to_go, route, route_on_masks
from hpec.slam.plan import OCCUPIED, UNKNOWN, astar, cost_grid, path_cost


def _world(rng, shape=(24, 20, 8)):
    s = np.zeros(shape, np.int8)
    s[rng.random(shape) < 0.06] = OCCUPIED
    s[10:14, :, :] = UNKNOWN
    s[:, 9, :5] = OCCUPIED  # a wall with a gap above
    return s


@pytest.mark.parametrize("shape", [(12, 10, 8), (30, 25, 6)])
def test_wavefront_equals_dijkstra(target, rng, shape):
    c = rng.uniform(1, 3, shape)
    c[rng.random(shape) < 0.2] = np.inf
    goal = (1, 2, 3)
    c[goal] = 1.0
    want = cost_to_go(c, goal)
    got = cost_to_go(c, goal, backend=target.backend, device=target.device)
    assert np.array_equal(np.isfinite(got), np.isfinite(want))
    np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-12, atol=0)


@pytest.mark.parametrize("unknown", ["free", "occupied", "penalised"])
def test_astar_cost_equals_dijkstra_and_the_path_is_valid(rng, unknown):
    s = _world(rng)
    c = cost_grid(s, 0.1, 0.1, unknown=unknown)
    start, goal = (0, 0, 7), (23, 19, 7)
    c[start] = c[goal] = 1.0
    d = cost_to_go(c, goal)
    if not np.isfinite(d[start]):
        with pytest.raises(ValueError, match="unreachable"):
            astar(c, start, goal)
        return
    path, cost = astar(c, start, goal)
    assert path[0] == start and path[-1] == goal
    assert all(np.isfinite(c[p]) for p in path)
    assert cost == pytest.approx(d[start], rel=1e-12) and cost == pytest.approx(path_cost(c, path), rel=1e-12)


def _valid_path(c, path, start, goal):
    cells = [tuple(int(v) for v in p) for p in path]
    assert cells[0] == start and cells[-1] == goal
    assert all(np.isfinite(c[p]) for p in cells)
    return path_cost(c, cells)  # checks each step is a 26-neighbour step


@pytest.mark.parametrize("unknown", ["free", "occupied", "penalised"])
def test_route_finds_the_astar_cost_on_every_backend(target, rng, unknown):
    """The wavefront planner (field until the start settles, then the walk down it): A*'s
    optimal cost (summed the other way: to rounding), a valid path of that cost; unreachable
    goals and walls refused as A* refuses them."""
    s = _world(rng)
    c = cost_grid(s, 0.1, 0.1, unknown=unknown)
    start, goal = (0, 0, 7), (23, 19, 7)
    c[start] = c[goal] = 1.0
    try:
        _, want = astar(c, start, goal)
    except ValueError:
        with pytest.raises(ValueError, match="unreachable"):
            route(c, start, goal, backend=target.backend, device=target.device)
        return
    r = route(c, start, goal, backend=target.backend, device=target.device)
    assert r.cost == pytest.approx(want, rel=1e-12)
    assert _valid_path(c, r.path, start, goal) == pytest.approx(r.cost, rel=1e-12)
    assert (r.sweeps == 0) == (target.backend == "numpy")


def test_route_stops_once_the_start_settles(accel_target):
    """A goal a few cells from the start in a long free grid: the sweeps stop near the start's
    distance (checked every 4), far before the whole field settles (which cost_to_go runs)."""
    c = np.ones((200, 6, 6))
    r = route(c, (10, 3, 3), (4, 3, 3), backend=accel_target.backend, device=accel_target.device, check_every=4)
    assert r.cost == pytest.approx(6.0) and len(r.path) == 7
    assert r.sweeps <= 12
    want = cost_to_go(c, (4, 3, 3))
    got = cost_to_go(c, (4, 3, 3), backend=accel_target.backend, device=accel_target.device)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert want[199, 3, 3] == pytest.approx(195.0)  # the far end, 195 cells away: more sweeps than the route ran


def test_route_bad_input(accel_target, rng):
    c = cost_grid(_world(rng), 0.1, 0.0)
    wall = tuple(int(v) for v in np.argwhere(np.isinf(c))[0])
    free = tuple(int(v) for v in np.argwhere(np.isfinite(c))[0])
    kw = dict(backend=accel_target.backend, device=accel_target.device)
    with pytest.raises(ValueError, match="goal .* wall"):
        route(c, free, wall, **kw)
    with pytest.raises(ValueError, match="start .* lies in an obstacle"):
        route(c, wall, free, **kw)
    with pytest.raises(ValueError, match="outside the grid"):
        route(c, (99, 0, 0), free, **kw)
    with pytest.raises(ValueError, match="whole grid indices"):
        route(c, (free[0] + 0.5, free[1], free[2]), free, **kw)
    with pytest.raises(TypeError, match="goal must be 3 whole numbers"):
        route(c, free, "abc", **kw)
    with pytest.raises(ValueError, match="whole grid indices"):
        astar(c, free, (free[0], free[1] + 0.25, free[2]))
    with pytest.raises(ValueError, match="check_every"):
        route(c, free, free, check_every=0, **kw)
    with pytest.raises(ValueError, match="do not fit"):
        route_on_masks(None, None, (4, 4, 4), (2, 0, 0), (5, 5, 5), (0, 0, 0), (1, 1, 1), unknown_cost=1.0, **kw)
    with pytest.raises(ValueError, match="unknown_cost"):
        route_on_masks(None, None, (4, 4, 4), (0, 0, 0), (5, 5, 5), (0, 0, 0), (1, 1, 1), unknown_cost=0.5, **kw)
    with pytest.raises(ValueError, match="goal .* outside"):
        route_on_masks(None, None, (4, 4, 4), (0, 0, 0), (5, 5, 5), (0, 0, 0), (5, 1, 1), unknown_cost=1.0, **kw)
    with pytest.raises(ValueError, match="device masks"):
        route_on_masks(None, None, (4, 4, 4), (0, 0, 0), (5, 5, 5), (0, 0, 0), (1, 1, 1), unknown_cost=1.0, backend="numpy")


def test_inflation_keeps_the_robot_radius_clear(rng):
    s = np.zeros((21, 21, 21), np.int8)
    s[10, 10, 10] = OCCUPIED
    c = cost_grid(s, 0.05, 0.15)  # 3 voxels
    g = np.stack(np.meshgrid(*[np.arange(21)] * 3, indexing="ij"))
    r2 = ((g - 10) ** 2).sum(axis=0)
    assert np.array_equal(np.isinf(c), r2 <= 9)


def test_planning_bad_input(rng):
    s = _world(rng)
    c = cost_grid(s, 0.1, 0.0)
    wall = tuple(int(v) for v in np.argwhere(np.isinf(c))[0])
    with pytest.raises(ValueError, match="wall|obstacle"):
        astar(c, (0, 0, 7), wall)
    with pytest.raises(ValueError, match="outside the grid"):
        astar(c, (0, 0, 7), (99, 0, 0))
    with pytest.raises(ValueError, match="start .* lies in an obstacle"):
        astar(c, wall, (23, 19, 7) if np.isfinite(c[23, 19, 7]) else tuple(np.argwhere(np.isfinite(c))[0]))
    with pytest.raises(ValueError, match="-1 \\(unknown\\)"):
        cost_grid(np.full((3, 3, 3), 7), 0.1)
    with pytest.raises(ValueError, match="unknown must be"):
        cost_grid(s, 0.1, unknown="maybe")
    with pytest.raises(ValueError, match="positive"):
        cost_to_go(np.zeros((3, 3, 3)), (0, 0, 0))


@pytest.fixture(scope="module")
def frame0(shared_data):
    shared_data("rgbd_3dmatch")
    from hpec.ogrid import points_from_depth
    from hpec.slam import bench as sb

    K, fr = sb.frames()
    pts, origin = points_from_depth(fr[0][0], K, fr[0][1], stride=2)
    return pts, origin, fr[0][1]


@pytest.mark.parametrize("bounded", [False, True])
def test_plan_from_device_masks_equals_the_host_plan(accel_target, frame0, bounded):
    """The planner on a Taichi / Warp map (bounded or block-sparse) takes the known state and the
    robot's inflation from the device (device_masks over the known box grown past the
    inflation, the EDT there); the numpy map takes its keys and a host EDT over the planning box.
    The same map gives the same state, inflation, cost and path, cell for cell."""
    from hpec.kernels.edt import squared_distance
    from hpec.ogrid import OccupancyGrid
    from hpec.slam.pipeline import SlamParams, _known_state, _plan
    from hpec.slam.plan import inflation_r2

    pts, origin, T = frame0
    bounds = np.stack([origin - 6.0, origin + 6.0]) if bounded else None
    grids = {}
    for be in ("numpy", accel_target.backend):
        g = OccupancyGrid(0.05, bounds=bounds if be != "numpy" else None, backend=be,
                          device=accel_target.device if be != "numpy" else "cpu")
        g.insert_point_cloud(pts, origin, max_range=5.0)
        grids[be] = g
    host, dev = grids["numpy"], grids[accel_target.backend]
    for radius in (0.1, 0.16):
        r2 = inflation_r2(0.05, radius)
        rpad = int(np.sqrt(r2)) + 1
        k0, st0, none = _known_state(host)
        k1, st1, inf1 = _known_state(dev, rpad, r2)
        assert none is None and np.array_equal(k1 + rpad, k0)
        inner = tuple(slice(rpad, n - rpad) for n in st1.shape)
        assert np.array_equal(st1[inner], st0) and (st1[~np.pad(np.ones(st0.shape, bool), rpad)] == UNKNOWN).all()
        assert np.array_equal(inf1, squared_distance(st1 == OCCUPIED) <= r2) and inf1.any()
        params = SlamParams(backend="numpy", robot_radius=radius)
        want = _plan(host, None, T, params, T)
        got = _plan(dev, None, T, SlamParams(backend=accel_target.backend, device=accel_target.device,
                                             robot_radius=radius, device_plan=False), T)  # A* (CUDA's default: the wavefront)
        assert want["status"] == got["status"] == "ok"
        assert got["cost"] == want["cost"] and np.array_equal(got["points"], want["points"])
        # the wavefront on the device over costs built there: A*'s cost, a valid path of it
        wf = _plan(dev, None, T, SlamParams(backend=accel_target.backend, device=accel_target.device,
                                            robot_radius=radius, device_plan=True), T)
        assert wf["status"] == "ok" and wf["cost"] == pytest.approx(want["cost"], rel=1e-12)
        cells = np.floor(wf["points"] / 0.05).astype(np.int64)
        assert np.array_equal(cells[[0, -1]], np.floor(want["points"][[0, -1]] / 0.05).astype(np.int64))
        assert (np.abs(np.diff(cells, axis=0)).max(axis=1) == 1).all()
        occ = np.argwhere(st1 == OCCUPIED) + k1  # occupied voxels' keys: the path is clear of the inflation
        d2 = ((cells[:, None, :] - occ[None, :, :]) ** 2).sum(axis=2).min(axis=1)
        assert (d2 > r2).all()
    with pytest.raises(ValueError, match="pad must be an integer"):
        dev.device_masks("state", -1)
    with pytest.raises(ValueError, match="need a Taichi or Warp map"):
        host.device_masks("state")


def test_block_map_mask_at_refuses_a_sub_box_that_misses_voxels(accel_target, frame0):
    from hpec.ogrid import OccupancyGrid

    pts, origin, _ = frame0
    g = OccupancyGrid(0.05, backend=accel_target.backend, device=accel_target.device)
    g.insert_point_cloud(pts, origin, max_range=5.0)
    key0, shape, known, occ = g.device_masks("state")
    from hpec.kernels.raycast import TREE_MAX

    with pytest.raises(ValueError, match="lie outside the sub-box"):
        g._blocks.mask_at(key0 + TREE_MAX + 1, shape, g.sensor.threshold)


@pytest.mark.parametrize("check_every", [1, 4, 8])
def test_taichi_sweep_graph(taichi_target, rng, check_every):
    """Taichi's sweeps as compute graphs (a chunk of them over its last sweep's box) give the
    field of one launch a sweep, bit for bit, after every chunk; the default where
    hpec.kernels.wavefront._taichi.GRAPH_CHECKED says the test has passed."""
    from hpec.kernels.wavefront import _taichi as tw
    from hpec.kernels.wavefront import WALL_BELOW, sweep_box

    shape = (30, 25, 6)
    c = rng.uniform(1, 3, shape)
    c[rng.random(shape) < 0.2] = np.inf
    goal, start = (3, 20, 2), (27, 1, 4)
    c[goal] = c[start] = 1.0
    rt = taichi_target
    C = tw.upload_costs(rt, c)
    runs = []
    for graph in (False, True):
        a, b, chk = tw.seeded(rt, shape, goal), tw.seeded(rt, shape, goal), tw.check_pair(rt)
        sw = tw.Sweeper(rt, C, a, b, chk, start, goal, graph=graph)
        fields, checks, k = [], [], 0
        while k < 40:
            tw.reset_pair(chk)
            sw.run(k, check_every)
            k += check_every
            fields.append(sw.a.to_numpy())
            checks.append(chk.to_numpy())
        runs.append((fields, checks))
    (f0, c0), (f1, c1) = runs
    assert all(np.array_equal(x, y) for x, y in zip(f0, f1)) and all(np.array_equal(x, y) for x, y in zip(c0, c1))
    reached = [(f < WALL_BELOW).sum() for f in f0]
    assert reached[-1] > reached[0] > 1 and sweep_box(shape, goal, 40)[1] == shape  # the chunks' boxes grew to all
    want = cost_to_go(c, goal)
    np.testing.assert_allclose(np.where(f0[-1] < WALL_BELOW, f0[-1], np.inf), want, rtol=1e-12)
    default = tw.Sweeper(rt, C, a, b, chk, start, goal).graph
    assert default == (tw.ti.lang.impl.current_cfg().arch in tw.GRAPH_CHECKED)
