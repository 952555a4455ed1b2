"""The bounded (dense, device-resident) map: OctoMap's answers inside the box, clipping counted,
every backend equal to the numpy reference voxel for voxel and report for report."""

import dataclasses

import numpy as np
import pytest

from hpec.backends import to_host
from hpec.kernels import raycast
from hpec.ogrid import OccupancyGrid, SensorModel, points_from_depth
from hpec.stereo.data import data_dir

pyoctomap = pytest.importorskip("pyoctomap")


def scans(rng, n=3, count=3000):
    for _ in range(n):
        yield rng.uniform([-2, -1.5, -1], [2, 1.5, 4], (count, 3)), rng.uniform(-0.3, 0.3, 3)


def test_enclosing_bounds_give_octomaps_map_on_every_backend(target):
    from test_octomap_agreement import assert_same_map

    folder = data_dir() / "rgbd_3dmatch"
    if not folder.is_dir():
        pytest.skip(f"no RGB-D data in {folder}")
    import cv2

    K = np.loadtxt(folder / "camera-intrinsics.txt")
    tree = pyoctomap.OcTree(0.05)
    grid = None
    for frame in ("000000", "000002"):
        depth = cv2.imread(str(folder / "seq-01" / f"frame-{frame}.depth.png"), cv2.IMREAD_UNCHANGED)
        pose = np.loadtxt(folder / "seq-01" / f"frame-{frame}.pose.txt")
        pts, origin = points_from_depth(depth, K, pose, stride=5)
        tree.insertPointCloud(pts, origin, max_range=5.0, lazy_eval=False, discretize=False)
        if grid is None:
            grid = OccupancyGrid(0.05, bounds=[origin - 5.1, origin + 5.1], backend=target.backend, device=target.device)
        rep = grid.insert_point_cloud(pts, origin, max_range=5.0)
        assert rep.clipped_rays == 0 and rep.clipped_points == 0
    assert_same_map(grid, tree, 0.05)


def test_clipped_map_is_the_unbounded_map_inside_the_box(rng):
    bounds = [[-1.0, -0.7, 0.2], [1.3, 0.9, 2.5]]
    free, box = OccupancyGrid(0.07), OccupancyGrid(0.07, bounds=bounds)
    reports = []
    for pts, org in scans(rng):
        free.insert_point_cloud(pts, org, max_range=3.0)
        reports.append(box.insert_point_cloud(pts, org, max_range=3.0))
    k, v = free.keys()
    lo, shape = box._box.lo, box._box.shape
    kk = raycast.unpack(k)
    inside = np.all((kk >= lo) & (kk < lo + shape), axis=1)
    kb, vb = box.keys()
    np.testing.assert_array_equal(kb, k[inside])
    np.testing.assert_array_equal(vb, v[inside])
    assert all(r.clipped_rays > 100 and r.clipped_points > 100 for r in reports)
    assert box.memory_bytes() == int(np.prod(shape)) * 4


def test_backends_equal_numpy_with_clipping(accel_target, rng):
    bounds = [[-1.0, -0.7, -0.5], [1.3, 0.9, 2.5]]
    sensor = SensorModel(prob_hit=0.9, prob_miss=0.3)  # reaches the clamps within a few scans
    ref = OccupancyGrid(0.07, bounds=bounds, sensor=sensor)
    dev = OccupancyGrid(0.07, bounds=bounds, sensor=sensor, backend=accel_target.backend, device=accel_target.device)
    for i, (pts, org) in enumerate(scans(rng, n=5)):
        pts[:4] = org + 0.001  # rays that never leave the origin's voxel
        pts[4:8] = [np.nan, 0, 0]
        mr = 2.5 if i % 2 else -1.0
        a = ref.insert_point_cloud(pts, org, max_range=mr)
        b = dev.insert_point_cloud(pts, org, max_range=mr)
        assert dataclasses.asdict(a) == dataclasses.asdict(b)
    for x, y, name in zip(ref.keys(), dev.keys(), ("keys", "log-odds")):
        np.testing.assert_array_equal(y, x, err_msg=name)
    lo, hi = sensor.clamp
    assert (ref.keys()[1] == hi).any() and (ref.keys()[1] == lo).any()
    cells = ref.memory_bytes() // 4
    assert dev.memory_bytes() == 5 * cells + -(-cells // 256)


def _device_array(target, p32):
    if target.backend == "warp":
        import warp as wp

        return wp.array(p32, dtype=wp.float32, device=target.device)
    import taichi as ti

    t = ti.ndarray(ti.f32, shape=p32.shape)
    t.from_numpy(p32)
    return t


def test_device_points_insert_as_host_points(accel_target, rng):
    bounds = [[-1.0, -0.7, -0.5], [1.3, 0.9, 2.5]]
    host = OccupancyGrid(0.07, bounds=bounds, backend=accel_target.backend, device=accel_target.device)
    dev = OccupancyGrid(0.07, bounds=bounds, backend=accel_target.backend, device=accel_target.device)
    for i, (pts, org) in enumerate(scans(rng, n=3)):
        pts = pts.astype(np.float32).astype(np.float64)  # what the device array holds
        pts[4:8] = [np.nan, 0, 0]
        pts[9, 2] = -np.inf
        mr = 2.5 if i % 2 else -1.0
        a = host.insert_point_cloud(pts, org, max_range=mr)
        b = dev.insert_point_cloud(_device_array(accel_target, pts.astype(np.float32)), org, max_range=mr)
        assert dataclasses.asdict(a) == dataclasses.asdict(b) and b.non_finite == 5
    for x, y, name in zip(host.keys(), dev.keys(), ("keys", "log-odds")):
        np.testing.assert_array_equal(y, x, err_msg=name)


def test_device_points_bad_input(accel_target):
    grid = OccupancyGrid(0.1, bounds=[[-1, -1, -1], [1, 1, 1]], backend=accel_target.backend,
                         device=accel_target.device)
    with pytest.raises(TypeError, match="float32 \\(N, 3\\)"):
        grid.insert_point_cloud(_device_array(accel_target, np.zeros((5, 2), np.float32)), np.zeros(3))
    with pytest.raises(ValueError, match="discretize"):
        grid.insert_point_cloud(_device_array(accel_target, np.ones((5, 3), np.float32)), np.zeros(3), discretize=True)
    if accel_target.backend == "warp":  # Taichi has no empty ndarrays
        rep = grid.insert_point_cloud(_device_array(accel_target, np.zeros((0, 3), np.float32)), np.zeros(3))
        assert rep.points == 0 and rep.free_voxels == 0


@pytest.mark.parametrize("ignore_unknown, max_range", [(False, -1.0), (True, 3.0), (False, 2.0), (True, 0.7)])
def test_device_cast_ray_equals_numpy(accel_target, rng, ignore_unknown, max_range):
    bounds = [[-1.5, -1.2, -0.4], [1.6, 1.3, 3.2]]
    ref = OccupancyGrid(0.1, bounds=bounds)
    dev = OccupancyGrid(0.1, bounds=bounds, backend=accel_target.backend, device=accel_target.device)
    for pts, org in scans(rng, n=2, count=1500):
        ref.insert_point_cloud(pts, org, max_range=2.5)
        dev.insert_point_cloud(pts, org, max_range=2.5)
    origins = np.vstack([rng.uniform(-0.3, 0.3, (250, 3)),  # free space near the scans' origins
                         rng.uniform([-1.4, -1.1, -0.3], [1.5, 1.2, 3.1], (40, 3)),  # anywhere in the box
                         [[0.0, 0.0, 0.0]] * 5, [[-1.45, 0.0, 1.0]] * 5])  # rays leaving the box soon
    dirs = rng.normal(size=(origins.shape[0], 3))
    dirs[250:255] = [[1, 0, 0], [0, -1, 0], [0, 0, 1], [1, 1, 0], [0, 0, -1]]  # ties on voxel faces
    dirs[-5:] = [-1, 0, 0]
    want = ref.cast_ray(origins, dirs, max_range=max_range, ignore_unknown=ignore_unknown)
    got = dev.cast_ray(origins, dirs, max_range=max_range, ignore_unknown=ignore_unknown)
    assert want[0].sum() > 20 and (~want[0]).sum() > 20  # hits and misses both
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert dev.cast_ray(np.zeros((0, 3)), np.zeros((0, 3)))[1].shape == (0, 3)


def test_bounded_save_load_and_queries(tmp_path, rng):
    g = OccupancyGrid(0.1, bounds=[[-2, -2, -1], [2, 2, 4]])
    for pts, org in scans(rng, n=2, count=500):
        g.insert_point_cloud(pts, org)
    g.save(tmp_path / "box.npz")
    back = OccupancyGrid.load(tmp_path / "box.npz")
    np.testing.assert_array_equal(back.bounds, g.bounds)
    for a, b in zip(g.keys(), back.keys()):
        np.testing.assert_array_equal(a, b)
    c, v = back.known_voxels()
    np.testing.assert_array_equal(back.log_odds(c), v)
    assert len(back) == len(g) > 0
    pts, org = next(scans(rng, n=1, count=200))
    assert dataclasses.asdict(back.insert_point_cloud(pts, org)) == dataclasses.asdict(g.insert_point_cloud(pts, org))


@pytest.mark.parametrize("bounds, match", [
    ([[0, 0, 0], [1, 1]], "bounds must be"),
    ([[0, 0, 0], [1, 1, np.nan]], "bounds must be"),
    ([[1, 0, 0], [0, 1, 1]], "bounds must be"),
    ([[0, 0, 0], [1e6, 1, 1]], "outside OctoMap's key range"),
    ([[-1000, -1000, -1000], [1000, 1000, 1000]], "a box may hold"),
])
def test_bad_bounds(bounds, match):
    with pytest.raises(ValueError, match=match):
        OccupancyGrid(0.05, bounds=bounds)


def test_device_masks(accel_target, rng):
    g = OccupancyGrid(0.1, bounds=[[-3, -3, -2], [3, 3, 5]], backend=accel_target.backend, device=accel_target.device)
    assert g.on_device and g.device_masks("state") is None and g.device_masks("occupied", 2) is None
    ref = OccupancyGrid(0.1)
    for pts, org in scans(rng, n=2):
        g.insert_point_cloud(pts, org)
        ref.insert_point_cloud(pts, org)
    keys, values = ref.keys()
    k = raycast.unpack(keys) - raycast.TREE_MAX

    def host(mask, shape):
        return to_host(mask).reshape(tuple(int(v) for v in shape)) != 0

    key0, shape, known, occ = g.device_masks("state")
    np.testing.assert_array_equal(key0, k.min(axis=0))
    np.testing.assert_array_equal(shape, k.max(axis=0) - k.min(axis=0) + 1)
    want_known = np.zeros(tuple(shape), bool)
    want_known[tuple((k - key0).T)] = True
    want_occ = np.zeros(tuple(shape), bool)
    o = k[values > g.sensor.threshold]
    want_occ[tuple((o - key0).T)] = True
    np.testing.assert_array_equal(host(known, shape), want_known)
    np.testing.assert_array_equal(host(occ, shape), want_occ)
    key0, shape, occ = g.device_masks("occupied", 2)
    np.testing.assert_array_equal(key0, o.min(axis=0) - 2)
    got = host(occ, shape)
    assert got.sum() == o.shape[0] and got[tuple((o - key0).T)].all()
    with pytest.raises(ValueError, match="'occupied' or 'state'"):
        g.device_masks("free")
    with pytest.raises(ValueError, match="need a Taichi or Warp map"):
        ref.device_masks()
