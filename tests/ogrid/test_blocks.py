"""The unbounded Taichi / Warp map (block-sparse on the device) against the numpy reference
(host-merged keys): voxel for voxel and report for report over scans that grow the pool and
the scan window, and through save / load."""

import dataclasses

import numpy as np
import pytest

from hpec.backends import to_host
from hpec.kernels import raycast
from hpec.ogrid import OccupancyGrid, SensorModel


# the scan window from the points' bounds (the CPU default) or origin +- max_range (a GPU's):
# the same maps and reports either way
WINDOWS = pytest.mark.parametrize("window", ["points", "range"])


@WINDOWS
def test_block_map_equals_numpy_over_growing_scans(accel_target, rng, window):
    sensor = SensorModel(prob_hit=0.9, prob_miss=0.3)  # reaches the clamps within a few scans
    ref = OccupancyGrid(0.06, sensor=sensor)
    dev = OccupancyGrid(0.06, sensor=sensor, backend=accel_target.backend, device=accel_target.device)
    dev._blocks = raycast.BlockMap(backend=accel_target.backend, device=accel_target.device, blocks=2, window=window)
    extents = [0.5, 2.0, 1.0, 3.5, 3.5]  # the window grows twice; the pool from 2 blocks many times
    for i, ext in enumerate(extents):
        pts = rng.uniform([-ext, -ext, -0.5], [ext, ext, ext], (2500, 3))
        pts[:3] = np.nan
        # the last scan elsewhere, pages of the block index away (pages of 16 blocks, the
        # origin's from -8 to 7: 7.68 m at 6 cm)
        org = rng.uniform(-0.3, 0.3, 3) + [16.0 * (i == 4), 0.0, 0.0]
        mr = 2.5 if i % 2 else -1.0
        a = ref.insert_point_cloud(pts, org, max_range=mr)
        b = dev.insert_point_cloud(pts, org, max_range=mr)
        assert dataclasses.asdict(a) == dataclasses.asdict(b)
        assert b.free_voxels > 1000 and b.non_finite == 3
    for x, y, name in zip(ref.keys(), dev.keys(), ("keys", "log-odds")):
        np.testing.assert_array_equal(y, x, err_msg=name)
    lo, hi = sensor.clamp
    assert (ref.keys()[1] == hi).any() and (ref.keys()[1] == lo).any()
    blocks = dev._blocks
    bkeys = np.unique(raycast.unpack(ref.keys()[0]) // 8, axis=0)
    assert blocks.blocks == bkeys.shape[0]
    pages = np.unique(raycast.index_page(bkeys)[0], axis=0)
    assert pages.shape[0] >= 3 and blocks._pool.page_capacity >= pages.shape[0]  # grown from one
    assert np.all(pages >= blocks._pool.top_lo) and np.all(pages < np.add(blocks._pool.top_lo, blocks._pool.top_shape))
    cells = int(np.prod(blocks._win.shape))
    top_cells = int(np.prod(blocks._pool.top_shape))
    assert blocks.memory_bytes() == (blocks._pool.capacity * 2060 + raycast.index_bytes(top_cells, blocks._pool.page_capacity)
                                     + cells + -(-cells // 256))
    assert dev.memory_bytes() == blocks.memory_bytes()
    assert dev.scratch_bytes() == cells + -(-cells // 256) and ref.scratch_bytes() == 0
    # queries read the host view of the pool
    p = rng.uniform(-2, 2, (500, 3))
    np.testing.assert_array_equal(dev.log_odds(p), ref.log_odds(p))


@WINDOWS
def test_block_map_window_at_the_edge_of_the_key_space(accel_target, rng, window):
    # origin +- max_range leaves OctoMap's key range (+-3276.8 m at 10 cm): the window falls back
    # to the points' ends, some of which lie outside it (dropped and counted)
    ref = OccupancyGrid(0.1)
    dev = OccupancyGrid(0.1, backend=accel_target.backend, device=accel_target.device)
    dev._blocks = raycast.BlockMap(backend=accel_target.backend, device=accel_target.device, window=window)
    org = np.array([3272.0, 0.3, -0.2])
    pts = org + rng.uniform([-4, -3, -2], [6, 3, 2], (2000, 3))
    a, b = ref.insert_point_cloud(pts, org, max_range=8.0), dev.insert_point_cloud(pts, org, max_range=8.0)
    assert dataclasses.asdict(a) == dataclasses.asdict(b) and b.outside > 50 and b.free_voxels > 500
    for x, y, name in zip(ref.keys(), dev.keys(), ("keys", "log-odds")):
        np.testing.assert_array_equal(y, x, err_msg=name)


def test_block_map_save_load(accel_target, rng, tmp_path):
    g = OccupancyGrid(0.1, backend=accel_target.backend, device=accel_target.device)
    g.insert_point_cloud(rng.uniform(-2, 2, (2000, 3)), np.zeros(3))
    g.save(tmp_path / "m.npz")
    back = OccupancyGrid.load(tmp_path / "m.npz", backend=accel_target.backend, device=accel_target.device)
    for x, y in zip(g.keys(), back.keys()):
        np.testing.assert_array_equal(y, x)
    # the loaded pool takes further scans as the original does
    pts, org = rng.uniform(-3, 3, (2000, 3)), rng.uniform(-0.2, 0.2, 3)
    g.insert_point_cloud(pts, org)
    back.insert_point_cloud(pts, org)
    for x, y in zip(g.keys(), back.keys()):
        np.testing.assert_array_equal(y, x)


def test_block_map_is_for_taichi_and_warp():
    with pytest.raises(ValueError, match="Taichi or Warp"):
        raycast.BlockMap(backend="numpy")


@WINDOWS
def test_block_map_takes_device_points(accel_target, rng, window):
    host = OccupancyGrid(0.07, backend=accel_target.backend, device=accel_target.device)
    dev = OccupancyGrid(0.07, backend=accel_target.backend, device=accel_target.device)
    dev._blocks = raycast.BlockMap(backend=accel_target.backend, device=accel_target.device, window=window)
    for i in range(4):
        pts = rng.uniform([-2, -1.5, -1], [2, 1.5, 4], (3000, 3)).astype(np.float32)
        org = rng.uniform(-0.3, 0.3, 3)
        pts[4:8] = [np.nan, 0, 0]
        pts[9, 2] = -np.inf
        if i >= 2:  # a point outside OctoMap's key range: the window falls back to the points' ends
            pts[11] = [1.0e5, 0.5, 0.5]
        mr = [-1.0, 2.5, -1.0, 1.0e5][i]  # the last: origin +- max_range leaves the key range too
        a = host.insert_point_cloud(pts.astype(np.float64), org, max_range=mr)
        b = dev.insert_point_cloud(dev._blocks.upload(pts), org, max_range=mr)
        assert dataclasses.asdict(a) == dataclasses.asdict(b) and b.non_finite == 5 and b.free_voxels > 1000
    assert b.outside == 1
    for x, y, name in zip(host.keys(), dev.keys(), ("keys", "log-odds")):
        np.testing.assert_array_equal(y, x, err_msg=name)
    # all non-finite: nothing inserted, all counted
    bad = dev.insert_point_cloud(dev._blocks.upload(np.full((6, 3), np.nan, np.float32)), np.zeros(3))
    assert bad.non_finite == 6 and bad.free_voxels == 0
    if accel_target.backend == "warp":
        import warp as wp

        wrong = wp.zeros((4, 2), dtype=wp.float32, device=accel_target.device)
    else:
        import taichi as ti

        wrong = ti.ndarray(ti.f32, shape=(4, 2))
    with pytest.raises(TypeError, match="float32 \\(N, 3\\)"):
        dev.insert_point_cloud(wrong, np.zeros(3))


def test_pool_box_and_mask_agree_with_numpy(accel_target, rng):
    # the pool's box of the voxels above a threshold (a thread a slab, atomic minima and maxima)
    # and its mask of them (by each block's key, voxels outside the mask left out), against numpy
    from hpec.kernels import raycast

    mod = raycast.backend_module(raycast.__name__, accel_target.backend)
    n = 9
    v = np.full((n, 512), -1.0e30, np.float32)
    v[1] = 1.0  # a full block
    for s in range(2, n):
        idx = rng.choice(512, size=int(rng.integers(1, 40)), replace=False)
        v[s, idx] = rng.uniform(-2, 2, idx.size)  # block 0 stays empty
    keys = rng.choice(np.arange(4000, 4012), size=(n, 3))
    keys[:, 0] = np.arange(4000, 4000 + n)  # distinct blocks
    pool = mod.Pool(accel_target, n + 3)
    pool.write(v.reshape(-1))
    pool.write_index(keys, np.full(1, -1), (0, 0, 0), (0, 0, 0), np.full(16**3, -1), [n] + [0] * (raycast.INDEX_STATE - 1))
    local = np.stack(np.unravel_index(np.arange(512), (8, 8, 8)), axis=1)
    for thr in (np.float32(0.0), np.float32(-1.0e29), np.float32(5.0)):
        above = np.concatenate([keys[s] * 8 + local[v[s] > thr] for s in range(n)])
        got = pool.box_above(n, thr)
        if not above.size:
            assert got is None
            continue
        np.testing.assert_array_equal(got[0], above.min(axis=0))
        np.testing.assert_array_equal(got[1], above.max(axis=0))
        assert pool.box_above(0, thr) is None
        key0 = got[0] + [3, -2, 5]  # a mask that cuts some of them off and reaches past the rest
        shape = got[1] - got[0] + 1
        want = np.zeros(shape, np.uint8)
        rel = above - key0
        inside = np.all((rel >= 0) & (rel < shape), axis=1)
        want[tuple(rel[inside].T)] = 1
        np.testing.assert_array_equal(to_host(pool.mask(n, key0, shape, thr)).reshape(want.shape), want)
        assert not to_host(pool.mask(0, key0, shape, thr)).any()


def test_pool_update_kernels_agree(accel_target, rng):
    # the block map's device allocation and update, a thread a touched block (CPU) and a thread
    # a voxel (GPU: a fixed number of threads stepping through the voxels), both run here on the
    # CPU from the same stamps: the same log-odds by block key, the stamps cleared, the index
    # pointing each touched block at its slot
    if accel_target.device != "cpu":
        pytest.skip("runs the GPU kernel on the CPU beside the CPU one")
    from hpec.kernels import raycast

    backend, rt = accel_target.backend, accel_target
    mod = raycast.backend_module(raycast.__name__, backend)
    st = np.zeros(16**3, np.uint8)
    idx = rng.choice(st.size, 300, replace=False)
    st[idx] = rng.integers(1, 3, idx.size)
    nb = np.array([2, 2, 2])
    blo = np.array([4087, 23, 1000])  # the window's blocks straddle index pages on two axes (pages of 16, from -8)
    pages = raycast.window_pages(blo, nb)
    got = []
    for per_voxel in (False, True):
        vol = mod.Volume(rt, (16, 16, 16), with_values=False)
        flags = np.zeros(vol.flags.shape[0], np.uint8)
        flags[np.unique(idx // 256)] = 1
        if backend == "taichi":
            vol.stamp.from_numpy(st)
            vol.flags.from_numpy(flags)
        else:
            vol.stamp.assign(st)
            vol.flags.assign(flags)
        pool = mod.Pool(rt, 8, pages=4)
        vol.per_voxel = per_voxel
        pool.cover(*pages)
        vol.touched_blocks(nb, blo, pool)
        counts, state = vol.update_pool(nb, blo, pages, pool, 0.85, -0.4, -2.0, 3.5)
        n = int(state[0])
        keys = pool.read_keys(n)
        order = np.lexsort(keys.T[::-1])
        got.append((counts, keys[order], pool.read(n).reshape(n, 512)[order], vol.read_stamps()))
        assert counts[4] + counts[5] == idx.size and counts[5] == int((st == 2).sum())
        assert not got[-1][3].any()
        touched = np.unique(np.stack(np.unravel_index(idx, (16, 16, 16)), axis=1) // 8, axis=0)
        np.testing.assert_array_equal(keys[order], touched + blo)
        page, local = raycast.index_page(keys)
        assert state[1] == np.unique(page, axis=0).shape[0] == 4 and not state[3:].any()
        top, pg = to_host(pool.top), to_host(pool.pages)
        for s in range(n):
            p = top[np.ravel_multi_index(tuple(page[s] - pool.top_lo), pool.top_shape)]
            assert pg[p * 16**3 + np.ravel_multi_index(tuple(local[s]), (16,) * 3)] == s
    for x, y in zip(*got):
        np.testing.assert_array_equal(y, x)


def test_block_map_window_check_leaves_the_map_as_it_was(accel_target, rng, monkeypatch):
    # a window too small for its scan (a bug the check exists for): RuntimeError, nothing
    # allocated or applied on the device, and the next scan goes in as the reference's
    ref = OccupancyGrid(0.1)
    dev = OccupancyGrid(0.1, backend=accel_target.backend, device=accel_target.device)
    dev._blocks = raycast.BlockMap(backend=accel_target.backend, device=accel_target.device, window="points")
    pts, org = rng.uniform(-2, 2, (1500, 3)), np.zeros(3)
    ref.insert_point_cloud(pts, org)
    dev.insert_point_cloud(pts, org)
    before = dev.keys()
    real = raycast._scan_window
    far = np.array([20.0, 0.0, 0.0])  # a scan into new index pages and blocks

    def shifted(*a, **k):  # the window moved by half the scan's reach
        lo, shape = real(*a, **k)
        return lo + shape // 2, shape

    monkeypatch.setattr(raycast, "_scan_window", shifted)
    with pytest.raises(RuntimeError, match="left their scan's window"):
        dev.insert_point_cloud(far + pts, far)
    monkeypatch.setattr(raycast, "_scan_window", real)
    bm = dev._blocks
    top = to_host(bm._pool.top)
    assert bm.blocks == np.unique(raycast.unpack(before[0]) // 8, axis=0).shape[0] and not (top == -2).any()
    for x, y in zip(before, dev.keys()):
        np.testing.assert_array_equal(y, x)
    a, b = ref.insert_point_cloud(far + pts, far), dev.insert_point_cloud(far + pts, far)
    assert dataclasses.asdict(a) == dataclasses.asdict(b)
    for x, y in zip(ref.keys(), dev.keys()):
        np.testing.assert_array_equal(y, x)


def test_taichi_dense_apply_per_voxel_equals_per_block(taichi_target, rng):
    """The dense box's update a thread a voxel (the GPU's, which also clears the block flags in its
    launch) gives the CPU's a-thread-a-block update: the same log-odds, counts, cleared stamps and
    flags. Run on the CPU, where both exist."""
    if taichi_target.device != "cpu":
        pytest.skip("runs the GPU kernel on the CPU beside the CPU one")
    from hpec.kernels import raycast

    mod = raycast.backend_module(raycast.__name__, "taichi")
    st = np.zeros(16**3, np.uint8)
    idx = rng.choice(st.size, 400, replace=False)
    st[idx] = rng.integers(1, 3, idx.size)
    values = rng.uniform(-1.5, 1.5, st.size).astype(np.float32)
    got = []
    for on_host in (True, False):
        vol = mod.Volume(taichi_target, (16, 16, 16), with_values=True)
        flags = np.zeros(vol.flags.shape[0], np.uint8)
        flags[np.unique(idx // mod.BLOCK)] = 1
        vol.stamp.from_numpy(st)
        vol.flags.from_numpy(flags)
        vol.write_values(values)
        vol.counts.fill(0)
        vol.on_host = on_host
        vol.apply(0.85, -0.4, -2.0, 3.5)
        got.append((vol.read_values(), vol.read_counts(), vol.read_stamps(), vol.flags.to_numpy()))
    for a, b in zip(*got):
        np.testing.assert_array_equal(a, b)
    assert not got[1][2].any() and not got[1][3].any() and got[1][1][4] + got[1][1][5] == idx.size
