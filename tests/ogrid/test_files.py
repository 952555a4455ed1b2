import numpy as np
import pytest

from hpec.ogrid import OccupancyGrid, SensorModel
from hpec.ogrid.bench import octomap_keys

pyoctomap = pytest.importorskip("pyoctomap")


@pytest.fixture
def grid(rng):
    g = OccupancyGrid(0.1, sensor=SensorModel(prob_hit=0.8))
    for _ in range(2):
        g.insert_point_cloud(rng.uniform([-1, -1, 0.5], [1, 1, 3], (500, 3)), rng.uniform(-0.1, 0.1, 3), max_range=2.5)
    return g


def test_save_load_is_lossless(tmp_path, grid):
    grid.save(tmp_path / "map.npz")
    back = OccupancyGrid.load(tmp_path / "map.npz")
    for a, b in zip(grid.keys(), back.keys()):
        np.testing.assert_array_equal(a, b)
    assert back.resolution == grid.resolution and back.sensor == grid.sensor


def test_load_rejects_other_files(tmp_path):
    np.savez(tmp_path / "x.npz", keys=np.zeros(3))
    with pytest.raises(ValueError, match="not an hpec occupancy map"):
        OccupancyGrid.load(tmp_path / "x.npz")


def test_octree_and_bt_export(tmp_path, grid):
    tree = grid.to_octree()
    k, v = octomap_keys(tree, 0.1)
    gk, gv = grid.keys()
    np.testing.assert_array_equal(k, gk)
    np.testing.assert_array_equal(v, gv)
    grid.export_bt(tmp_path / "map.bt")
    read = pyoctomap.OcTree(0.1)
    assert read.readBinary(str(tmp_path / "map.bt"))
    k2, v2 = octomap_keys(read, 0.1)
    np.testing.assert_array_equal(k2, gk)
    np.testing.assert_array_equal(v2 > 0, gv > grid.sensor.threshold)  # .bt keeps the state only


def test_open3d_cloud(grid):
    pc = grid.to_open3d()
    assert len(pc.points) == len(grid.occupied_voxels()) > 0
    assert len(grid.to_open3d(occupied_only=False).points) == len(grid)


def test_slice_image_and_png(tmp_path):
    g = OccupancyGrid(0.1)
    g.insert_point_cloud(np.array([[1.0, 0.0, 0.05], [0.0, 0.55, 0.05]]), [0.0, 0.0, 0.05])
    img, (x0, y0) = g.slice_image(0.05)
    # occupied end voxels are black, the rays white, the rest unknown
    ix, iy = int(round((1.05 - x0) / 0.1)), int(round((0.05 - y0) / 0.1))
    assert img[iy, ix] == 0 and img[int(round((0.05 - y0) / 0.1)), int(round((0.55 - x0) / 0.1))] == 255
    assert (img == 128).any() and set(np.unique(img)) <= {0, 128, 255}
    g.save_slice_png(tmp_path / "s.png", 0.05)
    assert (tmp_path / "s.png").stat().st_size > 0
    with pytest.raises(ValueError, match="no known voxel"):
        g.slice_image(3.0)


def test_stereo_disparity_feeds_the_map():
    import cv2

    from hpec import stereo
    from hpec.stereo import geometry
    from hpec.stereo.data import data_dir

    mav0 = data_dir() / "euroc_v1_01" / "mav0"
    if not mav0.is_dir():
        pytest.skip(f"no EuRoC data in {mav0}")
    f = sorted((mav0 / "cam0" / "data").glob("*.png"))[0]
    rect = geometry.Rectifier(geometry.load_euroc(mav0))
    left, right = rect.rectify(cv2.imread(str(f), 0), cv2.imread(str(mav0 / "cam1" / "data" / f.name), 0))
    disp = stereo.match(left, right, num_disparities=64, params=stereo.SGMParams(paths=4))
    grid = OccupancyGrid(0.1)
    rep = grid.insert_disparity(disp, rect.Q, max_range=6.0)
    pts, _ = geometry.points_from_disparity(disp, rect.Q)
    assert rep.points == pts.shape[0] > 100_000
    assert rep.occupied_voxels > 1000 and rep.free_voxels > rep.occupied_voxels
    # the camera's own voxel was seen through: known and free
    assert grid.log_odds(np.zeros((1, 3)))[0] < 0
