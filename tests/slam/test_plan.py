"""Planning: inflation by the distance field, A* against Dijkstra, the wavefront on every backend."""

import numpy as np
import pytest

from hpec.kernels.wavefront import cost_to_go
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
