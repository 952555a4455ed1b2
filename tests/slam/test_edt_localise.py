"""Exact EDT on every backend (scipy the reference) and localisation on the real 3DMatch frames."""

import numpy as np
import pytest

from hpec.kernels.edt import squared_distance


@pytest.mark.parametrize("shape, p", [((7, 9, 5), 0.05), ((30, 20, 25), 0.01), ((1, 1, 8), 0.3), ((40, 33, 1), 0.002)])
def test_edt_equals_scipy(target, rng, shape, p):
    m = rng.random(shape) < p
    m.flat[rng.integers(m.size)] = True
    want = squared_distance(m)
    got = squared_distance(m, backend=target.backend, device=target.device)
    assert got.dtype == np.int64 and np.array_equal(got, want)


def test_edt_single_voxel_is_the_squared_norm(target):
    m = np.zeros((9, 8, 7), bool)
    m[4, 3, 2] = True
    g = np.stack(np.meshgrid(*[np.arange(n) for n in m.shape], indexing="ij"))
    want = ((g - np.array([4, 3, 2])[:, None, None, None]) ** 2).sum(axis=0)
    assert np.array_equal(squared_distance(m, backend=target.backend, device=target.device), want)


@pytest.mark.parametrize("shape", [(7, 9, 5), (30, 20, 25), (2, 3, 40)])
def test_field_rows_equal_numpy_gradient(target, rng, shape):
    from hpec.kernels.edt import field_rows, rows_to_numpy

    m = rng.random(shape) < 0.05
    m.flat[rng.integers(m.size)] = True
    want = field_rows(m, 0.05)
    d = np.sqrt(squared_distance(m).astype(np.float64)) * 0.05  # the definition, independently
    np.testing.assert_array_equal(want.reshape(shape + (4,))[..., 0], d)
    for a, g in enumerate(np.gradient(d, 0.05)):
        np.testing.assert_array_equal(want.reshape(shape + (4,))[..., 1 + a], g)
    got = rows_to_numpy(field_rows(m, 0.05, backend=target.backend, device=target.device))
    # Warp: bit-exact; Taichi's fast_math may round a quotient differently (an ulp, ~3e-16 m)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
    if target.backend != "taichi":
        np.testing.assert_array_equal(got, want)


def test_edt_bad_input():
    with pytest.raises(ValueError, match="no occupied voxel"):
        squared_distance(np.zeros((3, 3, 3), bool))
    with pytest.raises(ValueError, match="3-D"):
        squared_distance(np.ones((3, 3), bool))
    with pytest.raises(TypeError, match="bool or uint8"):
        squared_distance(np.ones((3, 3, 3), np.float32))
    from hpec.kernels.edt import field_rows

    with pytest.raises(ValueError, match="at least 2 voxels"):
        field_rows(np.ones((1, 3, 3), bool), 0.05)
    with pytest.raises(ValueError, match="resolution"):
        field_rows(np.ones((3, 3, 3), bool), float("nan"))


@pytest.fixture(scope="module")
def scene(shared_data, pytestconfig):
    shared_data("rgbd_3dmatch")
    from hpec import backends
    from hpec.ogrid import OccupancyGrid
    from hpec.slam import bench as sb
    from hpec.slam.localise import DistanceField

    K, fr = sb.frames()
    # numpy's voxel set (the agreement tests), in 0.7 s instead of ~26; Taichi on the session's first
    # device, as Taichi keeps one arch a process (a CPU grid here made every Taichi CUDA test skip)
    device = pytestconfig.getoption("device").split(",")[0].strip()
    try:
        g = OccupancyGrid(sb.RES, backend="taichi", device=device)
    except (backends.BackendUnavailable, backends.BackendConflict) as e:
        pytest.skip(f"the scene's map is built with Taichi: {e}")
    g.insert_depth_image(fr[0][0], K, fr[0][1], max_range=sb.MAX_RANGE)
    return K, fr, DistanceField.from_points(g.occupied_voxels(), sb.RES)


def test_localises_3dmatch_frames_no_worse_than_open3d_icp(scene):
    import open3d as o3d

    from hpec.ogrid import points_from_depth
    from hpec.slam import bench as sb
    from hpec.slam.localise import register

    K, fr, field = scene
    T0 = fr[0][1]
    p0, _ = points_from_depth(fr[0][0], K, T0, stride=2)
    tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p0[np.linalg.norm(p0 - T0[:3, 3], axis=1) < 5]))
    tgt = tgt.voxel_down_sample(0.01)
    tgt.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.05, max_nn=30))
    for i in (1, 2):
        dep, Tg = fr[i]
        pc, _ = points_from_depth(dep, K, None, stride=sb.STRIDE)
        pc = pc[pc[:, 2] < sb.MAX_RANGE]
        r = register(pc, field, T0)
        assert r.status == "converged", r
        et, er = sb.pose_errors(r.T, Tg)
        icp = o3d.pipelines.registration.registration_icp(
            o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pc)), tgt, 0.05, T0,
            o3d.pipelines.registration.TransformationEstimationPointToPlane()).transformation
        it, ir = sb.pose_errors(icp, Tg)
        e0, _ = sb.pose_errors(T0, Tg)
        assert et < e0 and et <= it and er < 1.0 and er <= ir + 0.05, (i, et, er, it, ir)


def test_registration_from_device_points_equals_host_points(scene, accel_target):
    """Points already on the backend's device (as a points plan's valid_points gives them)
    register to the same pose, bit for bit, as the same points from the host; numpy refuses them."""
    from hpec import backends
    from hpec.ogrid import points_from_depth
    from hpec.slam import bench as sb
    from hpec.slam.localise import register

    K, fr, field = scene
    pc, _ = points_from_depth(fr[1][0], K, None, stride=sb.STRIDE)
    pc = np.ascontiguousarray(pc[pc[:, 2] < sb.MAX_RANGE], np.float64)
    be, dev = accel_target.backend, accel_target.device
    if be == "warp":
        wp = backends.import_warp()
        on_dev = wp.array(pc, dtype=wp.float64, device=backends.get_runtime(be, dev).device)
    else:
        ti = backends.import_taichi()
        on_dev = ti.ndarray(ti.f64, shape=pc.shape)
        on_dev.from_numpy(pc)
    a = register(pc, field, fr[0][1], backend=be, device=dev)
    b = register(on_dev, field, fr[0][1], backend=be, device=dev)
    assert a.status == b.status == "converged" and np.array_equal(a.T, b.T) and a.inliers == b.inliers
    with pytest.raises(ValueError, match="need that backend, not numpy"):
        register(on_dev, field, fr[0][1])
    other = "taichi" if be == "warp" else "warp"
    with pytest.raises(ValueError, match=f"need that backend, not {other}"):
        register(on_dev, field, fr[0][1], backend=other, device="cpu")


def test_divergence_is_reported(scene):
    from hpec.ogrid import points_from_depth
    from hpec.slam.localise import register

    K, fr, field = scene
    pc, _ = points_from_depth(fr[1][0], K, None, stride=8)
    far = fr[0][1].copy()
    far[:3, 3] += [3.0, 0, 0]  # three metres off: nothing matches
    assert register(pc, field, far).status == "diverged"
    with pytest.raises(ValueError, match="N >= 6"):
        register(pc[:3], field, far)
    with pytest.raises(ValueError, match="finite"):
        register(np.full((10, 3), np.nan), field, far)
    with pytest.raises(ValueError, match="4x4"):
        register(pc, field, np.eye(3))
    with pytest.raises(ValueError, match="rigid transform"):
        register(pc, field, 2 * far)  # scaled: not a rotation, last row 0, 0, 0, 2
    with pytest.raises(TypeError, match="points must be real"):
        register(pc.astype(complex), field, far)
    for name in ("huber", "max_rms"):
        with pytest.raises(ValueError, match=f"{name} must be None or a positive"):
            register(pc, field, far, **{name: -0.1})
    with pytest.raises(ValueError, match="min_inliers must be a share"):
        register(pc, field, far, min_inliers=1.5)


def test_normal_equations_agree_across_backends(target, scene, rng):
    from hpec.kernels import register as rk
    from hpec.ogrid import points_from_depth

    K, fr, field = scene
    pc, _ = points_from_depth(fr[1][0], K, None, stride=16)
    args = (field.shape, field.origin, field.resolution, 0.04, 0.12)
    T = fr[0][1]
    want = rk.unpack(rk.plan(pc, field.buffer(), *args).normal_equations(T))
    got = rk.unpack(rk.plan(pc, field.buffer(target.backend, target.device), *args, backend=target.backend,
                            device=target.device).normal_equations(T))
    np.testing.assert_allclose(got[0], want[0], rtol=1e-9, atol=1e-9 * np.abs(want[0]).max())
    np.testing.assert_allclose(got[1], want[1], rtol=1e-9, atol=1e-9 * np.abs(want[1]).max())
    assert got[2] == pytest.approx(want[2], rel=1e-12) and got[3] == want[3] and got[4] == pytest.approx(want[4], rel=1e-12)


@pytest.mark.parametrize("chunk, device_sum", [(1, True), (3, True), (16, True), (4, False)])
def test_warp_normal_equations_chunks_and_device_sum(warp_target, scene, chunk, device_sum):
    """Warp's points a thread and the two-pass device sum (CUDA's defaults: 4 and on) give numpy's
    sums to rounding, and a second evaluation repeats the first bit for bit."""
    from hpec.kernels import register as rk
    from hpec.kernels.register import _warp as rw

    K, fr, field = scene
    from hpec.ogrid import points_from_depth

    pc, _ = points_from_depth(fr[1][0], K, None, stride=16)
    args = (field.shape, field.origin, field.resolution, 0.04, 0.12)
    T = fr[0][1]
    want = rk.plan(pc, field.buffer(), *args).normal_equations(T)
    kp = rw.RegisterPlan(warp_target, np.ascontiguousarray(pc, np.float64), field.buffer("warp", warp_target.device),
                         *args, chunk=chunk, device_sum=device_sum)
    got = kp.normal_equations(T)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    assert np.array_equal(kp.normal_equations(T), got)
    with pytest.raises(ValueError, match="chunk must be a positive"):
        rw.RegisterPlan(warp_target, np.ascontiguousarray(pc, np.float64), field.buffer("warp", warp_target.device),
                        *args, chunk=0)


def test_field_from_a_bounded_map_is_built_on_the_device_and_equals_from_points(accel_target, rng):
    from hpec.ogrid import OccupancyGrid
    from hpec.slam.localise import DistanceField

    grid = OccupancyGrid(0.1, bounds=[[-1.2, -1.0, -0.3], [1.3, 1.1, 3.0]], backend=accel_target.backend,
                         device=accel_target.device)
    assert DistanceField.from_grid(grid) is None  # nothing occupied yet
    for _ in range(2):
        grid.insert_point_cloud(rng.uniform([-1, -0.8, 0.5], [1, 0.8, 2.8], (800, 3)), rng.uniform(-0.2, 0.2, 3))
    a = DistanceField.from_grid(grid)
    b = DistanceField.from_points(grid.occupied_voxels(), grid.resolution, backend=accel_target.backend,
                                  device=accel_target.device)
    assert a.shape == b.shape and min(a.shape) > 20
    np.testing.assert_array_equal(a.origin, b.origin)
    np.testing.assert_array_equal(a.rows(), b.rows())


def test_field_from_the_block_sparse_map_is_built_on_the_device_and_equals_from_points(accel_target, rng):
    """The unbounded Taichi / Warp map: its occupied mask comes from the block pool on the device
    (per-block bounds, then a scatter), with negative keys and blocks that hold only free voxels,
    and gives the field from the host's occupied voxels bit for bit."""
    from hpec.ogrid import OccupancyGrid
    from hpec.slam.localise import DistanceField

    grid = OccupancyGrid(0.1, backend=accel_target.backend, device=accel_target.device)
    assert DistanceField.from_grid(grid) is None  # no blocks yet
    grid.insert_point_cloud(np.array([[0.05, 0.05, 0.35]]), [0.05, 0.05, 0.05], max_range=0.2)  # free voxels only
    assert grid._blocks.blocks > 0 and grid.occupied_voxels().shape[0] == 0
    assert DistanceField.from_grid(grid) is None  # blocks, none occupied
    for _ in range(3):
        grid.insert_point_cloud(rng.uniform([-1.7, -0.9, -0.4], [0.9, 1.3, 2.6], (900, 3)), rng.uniform(-0.3, 0.3, 3))
    a = DistanceField.from_grid(grid)
    occ = grid.occupied_voxels()
    assert occ.min() < 0 < occ.max()
    b = DistanceField.from_points(occ, grid.resolution, backend=accel_target.backend, device=accel_target.device)
    assert a.shape == b.shape and min(a.shape) > 20
    np.testing.assert_array_equal(a.origin, b.origin)
    np.testing.assert_array_equal(a.rows(), b.rows())
    key0, shape, _ = grid.device_masks("occupied", 2)
    assert np.array_equal(key0, np.floor(occ / 0.1 + 1e-9).astype(np.int64).min(axis=0) - 2)
    # the state masks (the planner's) from the pool too: the known and occupied voxels, no more
    from hpec import backends

    key0, shape, known, occm = grid.device_masks("state", 1)
    kn = backends.to_host(known).reshape(tuple(shape)) != 0
    om = backends.to_host(occm).reshape(tuple(shape)) != 0
    want_known = np.floor(grid.known_voxels()[0] / 0.1).astype(np.int64) - key0
    want_occ = np.floor(occ / 0.1).astype(np.int64) - key0
    assert kn.sum() == want_known.shape[0] and kn[tuple(want_known.T)].all()
    assert om.sum() == want_occ.shape[0] and om[tuple(want_occ.T)].all()
    assert np.array_equal(key0, want_known.min(axis=0) + key0 - 1)


_FAR_FACE_SCRIPT = """
import numpy as np
from hpec.kernels import register as rk
shape, res, origin = (143, 9, 7), 0.05, np.array([-3.625, -0.2, 0.1])
rows = np.zeros((int(np.prod(shape)), 4)); rows[:, 0] = 1.0
hi = origin + (np.array(shape) - 1) * res
# beyond every far face, on it, and between it and 1e-6 voxel inside (where the clamp lands)
pts = np.array([hi + [0.3, 0, 0], hi + [0, 0.2, 0], hi + [0, 0, 0.2], hi, hi - 0.5e-6 * res, hi - [0.01, 0.01, 0.01]])
pts[:, 1:] = np.minimum(pts[:, 1:], hi[1:])
pts = np.vstack([pts, origin + [[0.1, 0.1, 0.1]] * 6])
for be in ("numpy", "taichi"):
    plan = rk.plan(pts, rk.upload_field(rows, backend=be), shape, origin, res, 0.1, 0.3, backend=be)
    print(be, repr(plan.normal_equations(np.eye(4))[27:].tolist()))
"""


def test_taichi_normal_equations_stay_inside_the_field_beyond_its_far_faces(tmp_path):
    """Points beyond (or just inside) the field's far faces: the Taichi kernel's clamp kept every
    trilinear read inside the field (Taichi's bounds checks on, TI_DEBUG=1) and gives numpy's
    sums. The clamp had been computed in float32 (143 - 1.000001 -> 142.0), which read one row
    past the field: garbage on a CPU, an illegal address on a GPU."""
    import os
    import subprocess
    import sys

    pytest.importorskip("taichi")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {**os.environ, "TI_DEBUG": "1", "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-c", _FAR_FACE_SCRIPT], capture_output=True, text=True, env=env,
                       cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    got = dict(line.split(" ", 1) for line in r.stdout.splitlines() if line.startswith(("numpy ", "taichi ")))
    assert got["taichi"] == got["numpy"], got


@pytest.mark.parametrize("tol, max_iterations", [(1e-6, 30), (1e-4, 30), (1e-6, 2)])
def test_device_search_makes_the_host_loops_decisions(scene, accel_target, tol, max_iterations):
    """The whole search on the device (Taichi / Warp) takes the steps the host loop takes: the
    same status, iterations and evaluations, the pose to rounding (the device's 6x6 elimination
    rounds unlike LAPACK's, Taichi's fast_math unlike IEEE division); also when max_iterations stops it and on a frame that diverges;
    a second run repeats the first bit for bit; numpy refuses on_device=True."""
    from hpec.ogrid import points_from_depth
    from hpec.slam.localise import register

    K, fr, field = scene
    be, dev = accel_target.backend, accel_target.device
    far = fr[0][1].copy()
    far[:3, 3] += [3.0, 0, 0]
    for i, T0 in ((1, fr[0][1]), (2, fr[0][1]), (1, far)):
        pc, _ = points_from_depth(fr[i][0], K, None, stride=8)
        pc = pc[pc[:, 2] < 5.0]
        host = register(pc, field, T0, tol=tol, max_iterations=max_iterations, backend=be, device=dev,
                        on_device=False)
        ref = register(pc, field, T0, tol=tol, max_iterations=max_iterations)
        got = register(pc, field, T0, tol=tol, max_iterations=max_iterations, backend=be, device=dev, on_device=True)
        again = register(pc, field, T0, tol=tol, max_iterations=max_iterations, backend=be, device=dev, on_device=True)
        assert (got.status, got.iterations, got.evaluations) == (host.status, host.iterations, host.evaluations)
        assert (got.status, got.iterations) == (ref.status, ref.iterations)
        assert got.evaluations > 1 and got.inliers == host.inliers
        # to rounding: Warp ~4e-16; Taichi (fast_math) up to ~2e-12 after 15 evaluations
        np.testing.assert_allclose(got.T, host.T, rtol=0, atol=1e-10)
        assert got.rms == pytest.approx(host.rms, rel=1e-9)
        assert np.array_equal(again.T, got.T) and again.evaluations == got.evaluations
        default = register(pc, field, T0, tol=tol, max_iterations=max_iterations, backend=be, device=dev)
        # None: the device for Taichi and on CUDA, the host loop for Warp's CPU
        assert np.array_equal(default.T, (got if accel_target.is_cuda or be == "taichi" else host).T)
    assert host.status == "diverged"
    assert max_iterations != 2 or ref.status == "max_iterations" or ref.iterations <= 2
    with pytest.raises(ValueError, match="on_device=True needs Taichi or Warp"):
        register(pc, field, fr[0][1], on_device=True)
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="max_iterations must be a positive integer"):
            register(pc, field, fr[0][1], max_iterations=bad, backend=be, device=dev)
    for bad in (0.0, -1e-6, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="tol must be a positive number"):
            register(pc, field, fr[0][1], tol=bad, backend=be, device=dev)
    with pytest.raises(ValueError, match="on_device must be True, False or None"):
        register(pc, field, fr[0][1], backend=be, device=dev, on_device="yes")


def test_edt_kept_buffers_do_not_leak_between_shapes_or_calls(accel_target, rng):
    """The device EDT keeps its working arrays a shape (Warp: the two most recent): fields of
    three shapes in turn, and again, each equal to numpy's, and a field taken before another
    is computed unchanged by it."""
    from hpec.kernels.edt import field_rows, rows_to_numpy

    masks = [rng.random(s) < 0.05 for s in ((7, 9, 5), (12, 6, 8), (7, 9, 5), (5, 5, 5), (12, 6, 8))]
    for m in masks:
        m.flat[rng.integers(m.size)] = True
    first = field_rows(masks[0], 0.05, backend=accel_target.backend, device=accel_target.device)
    kept = rows_to_numpy(first).copy()
    for m in masks[1:] + masks[:1]:
        got = squared_distance(m, backend=accel_target.backend, device=accel_target.device)
        assert np.array_equal(got, squared_distance(m))
        rows = rows_to_numpy(field_rows(m, 0.05, backend=accel_target.backend, device=accel_target.device))
        np.testing.assert_allclose(rows, field_rows(m, 0.05), rtol=0, atol=1e-14)
    np.testing.assert_array_equal(rows_to_numpy(first), kept)


@pytest.mark.parametrize("shape, p, radius", [((9, 11, 7), 0.02, 1), ((30, 20, 25), 0.003, 3), ((12, 8, 60), 0.0, 9),
                                              ((5, 6, 4), 0.05, 40)])
def test_truncated_edt_is_the_exact_one_capped(target, rng, shape, p, radius):
    """radius R: the exact squared distance capped at (R + 1)^2, on every backend, from a host or
    a device mask; the field's rows from it equal numpy's."""
    from hpec.kernels.edt import field_rows, rows_to_numpy

    m = rng.random(shape) < p
    m.flat[rng.integers(m.size)] = True
    exact = squared_distance(m)
    want = np.minimum(exact, (radius + 1) ** 2)
    assert (exact > (radius + 1) ** 2).any() or radius == 40  # the cap bites, except in the large-radius case
    got = squared_distance(m, backend=target.backend, device=target.device, radius=radius)
    assert got.dtype == np.int64 and np.array_equal(got, want)
    rows = rows_to_numpy(field_rows(m, 0.05, backend=target.backend, device=target.device, radius=radius))
    np.testing.assert_allclose(rows, field_rows(m, 0.05, radius=radius), rtol=0, atol=1e-14)


def test_truncated_field_from_a_device_mask_equals_numpy(accel_target, rng):
    from hpec import backends
    from hpec.kernels.edt import field_rows, field_rows_mask, rows_to_numpy

    m = rng.random((14, 9, 11)) < 0.01
    m.flat[rng.integers(m.size)] = True
    rt = backends.get_runtime(accel_target.backend, accel_target.device)
    if rt.backend == "warp":
        import warp as wp

        dm = wp.array(m.astype(np.uint8), dtype=wp.uint8, device=rt.device)
    else:
        import taichi as ti

        dm = ti.ndarray(ti.u8, shape=m.size)
        dm.from_numpy(m.astype(np.uint8).reshape(-1))
    rows = rows_to_numpy(field_rows_mask(dm, m.shape, 0.02, backend=rt.backend, device=rt.device, radius=2))
    np.testing.assert_allclose(rows, field_rows(m, 0.02, radius=2), rtol=0, atol=1e-14)


@pytest.mark.parametrize("radius", [0, -1, 2.5, True, 1 << 16])
def test_truncated_edt_rejects_a_bad_radius(radius):
    with pytest.raises(ValueError, match="radius must be None"):
        squared_distance(np.ones((3, 3, 3), bool), radius=radius)


def test_taichi_round_graph(scene, taichi_target):
    """Taichi's device search with its rounds as one compute graph a batch gives the plain
    launches' search bit for bit; the default on the CPU and CUDA, where this test has passed
    (hpec.kernels.register._taichi.GRAPH_CHECKED)."""
    from hpec.kernels import register as rk
    from hpec.kernels.register import _taichi
    from hpec.ogrid import points_from_depth

    K, fr, field = scene
    pc, _ = points_from_depth(fr[1][0], K, None, stride=8)
    pc = pc[pc[:, 2] < 5.0]
    buf = field.buffer(taichi_target.backend, taichi_target.device)
    plan = rk.plan(pc, buf, field.shape, field.origin, field.resolution, 0.04, 0.2, backend="taichi",
                   device=taichi_target.device)
    for batch in (1, 4):
        plain = plan.solve(fr[0][1], 1e-6, 30, on_device=True, batch=batch, graph=False)
        graphed = plan.solve(fr[0][1], 1e-6, 30, on_device=True, batch=batch, graph=True)
        assert (graphed.status, graphed.iterations, graphed.evaluations) == (plain.status, plain.iterations,
                                                                             plain.evaluations)
        assert np.array_equal(graphed.T, plain.T) and graphed.evaluations > 1
    default = plan.solve(fr[0][1], 1e-6, 30, on_device=True)
    assert np.array_equal(default.T, plain.T)
    assert _taichi.ti.lang.impl.current_cfg().arch in _taichi.GRAPH_CHECKED


@pytest.mark.parametrize("shape", [(17, 9, 12), (5, 40, 3)])
def test_taichi_edt_graph(taichi_target, rng, shape):
    """Taichi's three EDT passes as one compute graph give the three launches' squared distances
    bit for bit (and scipy's); the default where hpec.kernels.edt._taichi.GRAPH_CHECKED says
    this test has passed."""
    from scipy.ndimage import distance_transform_edt

    from hpec.kernels.edt import _taichi as te

    ti = te.ti
    m = rng.random(shape) < 0.05
    m[0, 0, 0] = True
    mask = ti.ndarray(ti.u8, shape=m.size)
    mask.from_numpy(m.reshape(-1).astype(np.uint8))
    got = [te._sq_from_mask(mask, shape, graph=g).to_numpy()[: m.size].copy() for g in (False, True, False)]
    assert np.array_equal(got[0], got[1]) and np.array_equal(got[1], got[2])
    want = np.round(distance_transform_edt(~m) ** 2).astype(np.int64).reshape(-1)
    assert np.array_equal(got[1], want)
    assert (ti.lang.impl.current_cfg().arch in te.GRAPH_CHECKED) != taichi_target.is_cuda


def test_taichi_search_buffers_grow_only(scene, taichi_target):
    """The device search's kept chunk buffer only grows: a search over fewer points after one over
    many reads only its own chunks (the same pose, bit for bit, as before the big one)."""
    from hpec.kernels.register import CHUNK
    from hpec.kernels.register import _taichi as tr
    from hpec.ogrid import points_from_depth
    from hpec.slam.localise import register

    K, fr, field = scene
    pcs = []
    for stride in (8, 2):
        pc, _ = points_from_depth(fr[1][0], K, None, stride=stride)
        pcs.append(pc[pc[:, 2] < 5.0])
    small, big = pcs
    assert -(-big.shape[0] // CHUNK) > 2 * -(-small.shape[0] // CHUNK)
    kw = dict(backend="taichi", device=taichi_target.device, on_device=True)
    before = register(small, field, fr[0][1], **kw)
    register(big, field, fr[0][1], **kw)
    after = register(small, field, fr[0][1], **kw)
    assert tr._round_buffers(1)[0].shape[0] >= -(-big.shape[0] // CHUNK)
    assert np.array_equal(after.T, before.T) and (after.status, after.evaluations) == (before.status, before.evaluations)


@pytest.mark.parametrize("bounded", [False, True])
def test_field_reuse_takes_over_the_rows_and_gives_the_same_field(accel_target, rng, bounded):
    """``from_grid(reuse=old)`` (the SLAM loop's previous field): the same field as a fresh one
    while the map grows (the old rows taken over where they fit, a quarter more allocated where
    not), registration on it as on the fresh one; the old field raises once emptied, and an empty
    map leaves it as it was. Bad ``reuse`` and ``out`` refused."""
    from hpec.kernels.edt import field_rows_mask, new_rows
    from hpec.ogrid import OccupancyGrid
    from hpec.slam.localise import DistanceField, register

    be, dev = accel_target.backend, accel_target.device
    bounds = [[-1.2, -1.0, -0.3], [1.3, 1.1, 3.0]] if bounded else None
    grid = OccupancyGrid(0.1, bounds=bounds, backend=be, device=dev)
    seed = DistanceField.from_points(np.array([[0.0, 0.0, 1.0], [0.5, 0.2, 1.5]]), 0.1, backend=be, device=dev)
    assert DistanceField.from_grid(grid, reuse=seed) is None and seed.rows().shape[1] == 4  # kept: nothing built
    prev, sizes = seed, []
    for k in range(4):
        grid.insert_point_cloud(rng.uniform([-1, -0.8, 0.5], [1, 0.8, 1.0 + 0.5 * k], (600, 3)), rng.uniform(-0.2, 0.2, 3))
        got = DistanceField.from_grid(grid, reuse=prev)
        fresh = DistanceField.from_grid(grid)
        with pytest.raises(ValueError, match="handed to a newer field"):
            prev.rows()
        assert got.shape == fresh.shape and np.array_equal(got.origin, fresh.origin)
        np.testing.assert_array_equal(got.rows(), fresh.rows())
        pts = grid.occupied_voxels() + [0.02, -0.01, 0.015]
        a, b = (register(pts, f, np.eye(4), backend=be, device=dev) for f in (got, fresh))
        assert np.array_equal(a.T, b.T) and a.evaluations == b.evaluations > 1
        sizes.append((int(np.prod(got.shape)), got._live()[(be, dev)].shape[0]))
        prev = got
    assert all(cap >= n for n, cap in sizes) and any(cap > n for n, cap in sizes)  # headroom, reused or grown
    with pytest.raises(ValueError, match="handed to a newer field"):
        DistanceField.from_grid(grid, reuse=seed)
    with pytest.raises(TypeError, match="reuse must be a DistanceField"):
        DistanceField.from_grid(grid, reuse="rows")
    key0, shape, mask = grid.device_masks("occupied", 10)
    with pytest.raises(ValueError, match="out must be a float64"):
        field_rows_mask(mask, shape, 0.1, backend=be, device=dev, out=new_rows(int(np.prod(shape)) - 1, backend=be,
                                                                              device=dev))
    with pytest.raises(ValueError, match="n must be a positive"):
        new_rows(0, backend=be, device=dev)
