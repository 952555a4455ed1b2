"""The numpy map equals OctoMap (pyoctomap's bundled C++ library) voxel for voxel."""

import bz2

import numpy as np
import pytest

from hpec.ogrid import OccupancyGrid, SensorModel, points_from_depth
from hpec.ogrid.bench import octomap_keys
from hpec.stereo.data import data_dir

pyoctomap = pytest.importorskip("pyoctomap")


def assert_same_map(grid, tree, res):
    ko, vo = octomap_keys(tree, res)
    kg, vg = grid.keys()
    assert kg.size == ko.size, f"{kg.size} voxels, OctoMap {ko.size}"
    assert np.array_equal(kg, ko), f"{np.setxor1d(kg, ko).size} voxels in one map only"
    assert np.array_equal(vg, vo), f"log-odds differ by up to {np.abs(vg - vo).max()}"


@pytest.mark.parametrize("max_range", [-1.0, 3.0])
@pytest.mark.parametrize("discretize", [False, True])
@pytest.mark.parametrize("res", [0.05, 0.13])
def test_synthetic_scans(rng, max_range, discretize, res):
    tree, grid = pyoctomap.OcTree(res), OccupancyGrid(res)
    for _ in range(3):
        pts = rng.uniform([-2, -1.5, 0.5], [2, 1.5, 5], (4000, 3))
        org = rng.uniform(-0.5, 0.5, 3)
        tree.insertPointCloud(pts, org, max_range=max_range, lazy_eval=False, discretize=discretize)
        grid.insert_point_cloud(pts, org, max_range=max_range, discretize=discretize)
    assert_same_map(grid, tree, res)


def test_real_laser_scan():
    path = data_dir() / "octomap" / "scan.dat.bz2"
    if not path.is_file():
        pytest.skip(f"no OctoMap scan at {path}")
    pts = np.loadtxt(bz2.open(path, "rt"))[::3]
    origin = np.zeros(3)  # the file records no sensor origin
    tree, grid = pyoctomap.OcTree(0.1), OccupancyGrid(0.1)
    tree.insertPointCloud(pts, origin, max_range=-1.0, lazy_eval=False, discretize=False)
    grid.insert_point_cloud(pts, origin)
    assert_same_map(grid, tree, 0.1)


def test_real_rgbd_frames():
    import cv2

    folder = data_dir() / "rgbd_3dmatch"
    if not folder.is_dir():
        pytest.skip(f"no RGB-D data in {folder}")
    K = np.loadtxt(folder / "camera-intrinsics.txt")
    tree, grid = pyoctomap.OcTree(0.05), OccupancyGrid(0.05)
    for frame in ("000000", "000001"):
        depth = cv2.imread(str(folder / "seq-01" / f"frame-{frame}.depth.png"), cv2.IMREAD_UNCHANGED)
        pose = np.loadtxt(folder / "seq-01" / f"frame-{frame}.pose.txt")
        pts, origin = points_from_depth(depth, K, pose, stride=4)
        tree.insertPointCloud(pts, origin, max_range=5.0, lazy_eval=False, discretize=False)
        grid.insert_depth_image(depth, K, pose, max_range=5.0, stride=4)
    assert_same_map(grid, tree, 0.05)
    assert len(grid.occupied_voxels()) > 1000


def test_report_queries_and_no_op():
    grid = OccupancyGrid(0.1)
    pts = np.array([[1.0, 0.0, 0.0], [np.nan, 0, 0], [0.0, 9.0, 0.0], [np.inf, 1, 1]])
    rep = grid.insert_point_cloud(pts, [0.0, 0.0, 0.0], max_range=5.0)
    assert rep.points == 4 and rep.non_finite == 2 and rep.beyond_max_range == 1 and rep.occupied_voxels == 1
    lo = grid.log_odds(np.array([[1.0, 0.0, 0.0], [0.55, 0.0, 0.0], [-3.0, -3.0, -3.0]]))
    s = SensorModel()
    assert lo[0] == s.hit and lo[1] == s.miss and np.isnan(lo[2])
    p = grid.occupancy(np.array([[1.0, 0.0, 0.0]]))
    assert p[0] == pytest.approx(0.7, abs=1e-6)
    before = grid.keys()
    rep = grid.insert_point_cloud(np.zeros((0, 3)), [0.0, 0.0, 0.0])
    assert rep.points == 0 and all(np.array_equal(a, b) for a, b in zip(before, grid.keys()))
    np.testing.assert_allclose(grid.occupied_voxels(), [[1.05, 0.05, 0.05]])


def test_clamping_after_many_hits():
    grid = OccupancyGrid(0.1)
    for _ in range(20):
        grid.insert_point_cloud(np.array([[1.0, 0.0, 0.0]]), [0.0, 0.0, 0.0])
    lo, hi = SensorModel().clamp
    assert grid.log_odds(np.array([[1.0, 0.0, 0.0]]))[0] == hi
    assert grid.log_odds(np.array([[0.5, 0.0, 0.0]]))[0] == lo


@pytest.mark.parametrize("call, err, match", [
    (lambda: OccupancyGrid(0), ValueError, "resolution must be a positive"),
    (lambda: OccupancyGrid(float("nan")), ValueError, "resolution must be a positive"),
    (lambda: OccupancyGrid(0.1).insert_point_cloud(np.zeros((3, 2)), [0, 0, 0]), ValueError, r"points must have shape \(N, 3\)"),
    (lambda: OccupancyGrid(0.1).insert_point_cloud(np.zeros((3, 3)), [0, np.nan, 0]), ValueError, "origin must be 3 finite"),
    (lambda: OccupancyGrid(0.1).insert_point_cloud(np.zeros((3, 3)), [0, 0]), ValueError, "origin must be 3 finite"),
    (lambda: OccupancyGrid(0.1).log_odds(np.zeros(3)), ValueError, r"points must have shape \(N, 3\)"),
    # complex values would lose their imaginary part; strings fail before numpy's own message
    (lambda: OccupancyGrid(0.1).insert_point_cloud(np.ones((3, 3), complex), [0, 0, 0]), TypeError,
     "points must be real numbers"),
    (lambda: OccupancyGrid(0.1).insert_point_cloud([["a", "b", "c"]], [0, 0, 0]), TypeError, "points must be real"),
    (lambda: OccupancyGrid(0.1).insert_point_cloud(np.zeros((3, 3)), np.zeros(3, complex)), TypeError,
     "origin must be real"),
    (lambda: OccupancyGrid(0.1).occupancy(np.ones((2, 3), complex)), TypeError, "points must be real"),
    (lambda: OccupancyGrid(0.1).cast_ray([[0, 0, 0]], [["x", "y", "z"]]), TypeError, "directions must be real"),
    (lambda: SensorModel(prob_hit=1.2), ValueError, "prob_hit must be a probability"),
    (lambda: SensorModel(prob_hit=0.4), ValueError, "prob_miss < 0.5 < prob_hit"),
    (lambda: points_from_depth(np.zeros((4, 4)), np.eye(2)), ValueError, "intrinsics must be"),
    (lambda: points_from_depth(np.zeros((4, 4)), np.eye(3), stride=0), ValueError, "stride must be >= 1"),
    (lambda: points_from_depth(np.zeros((4, 4)), np.eye(3), stride=2.0), TypeError, "stride must be an integer"),
])
def test_bad_input(call, err, match):
    with pytest.raises(err, match=match):
        call()


@pytest.mark.parametrize("max_range", [-1.0, 2.5])
def test_backends_cast_the_same_rays(accel_target, rng, max_range):
    from hpec.kernels import raycast

    pts = rng.uniform([-2, -1.5, -1], [2, 1.5, 4], (3000, 3))
    pts[:5] = [0.01, 0.02, 0.03]  # rays that never leave the origin's voxel
    org = rng.uniform(-0.2, 0.2, 3)
    want = raycast.scan_update(pts, org, 0.07, max_range)
    got = raycast.scan_update(pts, org, 0.07, max_range, backend=accel_target.backend, device=accel_target.device)
    assert want[0].size > 1000 and want[1].size > 1000
    for name, w, g in zip(("free", "occupied", "counts"), want, got):
        np.testing.assert_array_equal(g, w, err_msg=name)


@pytest.mark.parametrize("max_range", [-1.0, 2.5, 0.0])
def test_backends_cast_the_same_rays_with_points_outside_the_key_range(accel_target, rng, max_range):
    # the scan's window falls back to the end points' keys when the bounding box leaves the tree
    from hpec.kernels import raycast

    pts = rng.uniform([-2, -1.5, -1], [2, 1.5, 4], (500, 3))
    pts[7] = [1.0e5, 0.5, 0.5]  # key ~1e6 at 7 cm: outside OctoMap's 16-bit keys
    pts[8] = [-3.0, -2.0e5, 1.0]
    org = rng.uniform(-0.2, 0.2, 3)
    want = raycast.scan_update(pts, org, 0.07, max_range)
    got = raycast.scan_update(pts, org, 0.07, max_range, backend=accel_target.backend, device=accel_target.device)
    assert want[2][0] == 2  # both counted outside
    for name, w, g in zip(("free", "occupied", "counts"), want, got):
        np.testing.assert_array_equal(g, w, err_msg=name)


def test_backend_maps_equal_octomap_on_a_real_frame(target):
    import cv2

    folder = data_dir() / "rgbd_3dmatch"
    if not folder.is_dir():
        pytest.skip(f"no RGB-D data in {folder}")
    K = np.loadtxt(folder / "camera-intrinsics.txt")
    depth = cv2.imread(str(folder / "seq-01" / "frame-000002.depth.png"), cv2.IMREAD_UNCHANGED)
    pose = np.loadtxt(folder / "seq-01" / "frame-000002.pose.txt")
    pts, origin = points_from_depth(depth, K, pose, stride=5)
    tree = pyoctomap.OcTree(0.05)
    tree.insertPointCloud(pts, origin, max_range=5.0, lazy_eval=False, discretize=False)
    grid = OccupancyGrid(0.05, backend=target.backend, device=target.device)
    grid.insert_point_cloud(pts, origin, max_range=5.0)
    assert_same_map(grid, tree, 0.05)


@pytest.mark.parametrize("ignore_unknown, max_range", [(False, -1.0), (True, 3.0), (False, 2.0)])
def test_cast_ray_matches_octomap(rng, ignore_unknown, max_range):
    res = 0.1
    pts = rng.uniform([-2, -1.5, 0.5], [2, 1.5, 4], (3000, 3))
    org = np.array([0.01, 0.02, 0.03])
    tree = pyoctomap.OcTree(res)
    tree.insertPointCloud(pts, org, max_range=-1.0, lazy_eval=False, discretize=False)
    grid = OccupancyGrid(res)
    grid.insert_point_cloud(pts, org)
    origins, dirs = rng.uniform(-0.3, 0.3, (150, 3)), rng.normal(size=(150, 3))
    hit, ends = grid.cast_ray(origins, dirs, max_range=max_range, ignore_unknown=ignore_unknown)
    assert hit.any() and not hit.all()
    for i in range(len(origins)):
        end = np.zeros(3)
        h = tree.castRay(origins[i], dirs[i], end, ignore_unknown, max_range)
        assert h == hit[i], i
        if h:
            np.testing.assert_allclose(ends[i], end, atol=1e-6)


def test_cast_ray_bad_input():
    grid = OccupancyGrid(0.1)
    with pytest.raises(ValueError, match=r"direction is \(0, 0, 0\)"):
        grid.cast_ray([0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="must be finite"):
        grid.cast_ray([0, np.nan, 0], [1, 0, 0])
    with pytest.raises(ValueError, match=r"must be \(N, 3\)"):
        grid.cast_ray(np.zeros((2, 2)), np.ones((2, 2)))
