"""Every SGM stage on Taichi and Warp equals the numpy reference bit for bit."""

import functools

import numpy as np
import pytest

from hpec.kernels.sgm import STAGES, SGMParams, make_plan
from hpec.stereo import to_grey
from hpec.stereo.data import SCENES, load_pair


def _run(shape, min_d, num_d, params, left, right, backend, device):
    plan = make_plan(shape, min_d, num_d, params, backend=backend, device=device)
    plan.upload(left, right)
    plan.run()
    skip = {"right"} if not params.lr_check else set()
    if params.cost != "census":
        skip |= {"census_left", "census_right"}
    return {s: plan.fetch_stage(s) for s in STAGES if s not in skip}


def _assert_stages_equal(ref, got):
    for stage, want in ref.items():
        have = got[stage]
        assert have.dtype == want.dtype and have.shape == want.shape, stage
        diff = np.count_nonzero(have != want)
        assert diff == 0, f"stage {stage}: {diff} of {want.size} elements differ"


@pytest.mark.parametrize(
    "shape, min_d, num_d, params",
    [
        ((37, 53), 0, 11, SGMParams()),
        ((29, 61), 3, 17, SGMParams(census_width=5, census_height=5, paths=8, adaptive_p2=True)),
        ((40, 33), -4, 9, SGMParams(paths=4, uniqueness=0.8, lr_max_diff=0)),
        ((23, 47), 1, 2, SGMParams(census_width=7, census_height=3, subpixel=False, median=False, lr_check=False)),
        ((16, 20), 0, 1, SGMParams(census_width=3, census_height=3)),
        ((31, 47), 0, 13, SGMParams(cost="ad", p1=8, p2=96)),
        ((33, 41), 2, 9, SGMParams(cost="bt", p1=8, p2=96, adaptive_p2=True, paths=4)),
        ((12, 7), -1, 4, SGMParams()),  # narrower than the census window and than one 16-pixel group
    ],
)
def test_random_images(accel_target, rng, shape, min_d, num_d, params):
    left = rng.integers(0, 256, shape).astype(np.uint8)
    # The right view: the left shifted by a few pixels plus noise, so matches exist.
    right = np.clip(np.roll(left, -5, axis=1).astype(int) + rng.integers(-8, 9, shape), 0, 255).astype(np.uint8)
    ref = _run(shape, min_d, num_d, params, left, right, "numpy", "cpu")
    _assert_stages_equal(ref, _run(shape, min_d, num_d, params, left, right, accel_target.backend, accel_target.device))


def test_uint16_images(accel_target, rng):
    shape, params = (31, 45), SGMParams(adaptive_p2=True)
    left = rng.integers(0, 65536, shape).astype(np.uint16)
    right = np.roll(left, -3, axis=1)
    ref = _run(shape, 0, 12, params, left, right, "numpy", "cpu")
    _assert_stages_equal(ref, _run(shape, 0, 12, params, left, right, accel_target.backend, accel_target.device))


@functools.lru_cache(maxsize=None)
def _reference(scene):
    pair = load_pair(scene)
    left, right = to_grey(pair.left), to_grey(pair.right)
    return left, right, _run(left.shape, 0, 64, SGMParams(), left, right, "numpy", "cpu")


@pytest.mark.parametrize("scene", SCENES)
def test_real_pairs(accel_target, scene):
    try:
        left, right, ref = _reference(scene)
    except FileNotFoundError as e:
        pytest.skip(str(e))
    _assert_stages_equal(ref, _run(left.shape, 0, 64, SGMParams(), left, right, accel_target.backend, accel_target.device))


@pytest.mark.parametrize("aggregation", ["tile", "lanes", "shfl", "words"])
@pytest.mark.parametrize(
    "shape, min_d, num_d, params",
    [((37, 53), 0, 11, SGMParams()), ((29, 61), 3, 40, SGMParams(adaptive_p2=True)), ((20, 25), -2, 33, SGMParams(paths=4)),
     ((12, 40), 0, 64, SGMParams(cost="ad")), ((9, 70), 1, 65, SGMParams(p2=250)),
     ((15, 44), 0, 20, SGMParams(lr_check=False, subpixel=False, median=False))],
)
def test_warp_tile_aggregation(warp_target, rng, shape, min_d, num_d, params, aggregation):
    """Warp's block-per-line aggregations equal numpy: "tile" (a lane per disparity), "shfl"
    (CUDA only: the lanes layout by warp intrinsics; the CUDA default where words cannot run) and "lanes" (every path in one launch, 32 lanes a line, several disparities a
    lane, each path's costs in uint8 or, for the intensity cost and a large P2, uint16; then the
    sum, winner and right-view winner in one pass, 32 lanes a pixel) and "words" (the lanes layout
    with consecutive disparities a lane as 32-bit words; a multiple of 4 disparities; the CUDA default). On the CPU
    they run with Warp's CPU blocks, so they are checked here without a GPU."""
    from hpec.kernels.sgm import _warp

    if aggregation == "shfl" and not warp_target.is_cuda:  # warp intrinsics: CUDA only
        with pytest.raises(ValueError, match="shfl aggregation needs CUDA"):
            _warp.SGMPlan(warp_target, shape, min_d, num_d, params, aggregation=aggregation)
        return
    if aggregation == "words" and num_d % 4:
        with pytest.raises(ValueError, match="words aggregation needs num_disparities a multiple of 4"):
            _warp.SGMPlan(warp_target, shape, min_d, num_d, params, aggregation=aggregation)
        return
    left = rng.integers(0, 256, shape).astype(np.uint8)
    right = np.roll(left, -3, axis=1)
    ref = _run(shape, min_d, num_d, params, left, right, "numpy", "cpu")
    plan = _warp.SGMPlan(warp_target, shape, min_d, num_d, params, aggregation=aggregation)
    plan.upload(left, right)
    plan.run()
    assert plan.aggregation == aggregation
    auto = _warp.SGMPlan(warp_target, shape, min_d, num_d, params)
    assert auto.aggregation == (("words" if num_d % 4 == 0 else "shfl") if warp_target.is_cuda else "line")
    if aggregation in ("lanes", "shfl", "words"):
        assert plan.ltype.__name__ == ("uint8" if params.worst_cost + params.p2 <= 255 else "uint16")
    for stage in [st for st in ("selected", "right", "checked", "disparity16", "summed") if st in ref]:  # summed last
        np.testing.assert_array_equal(plan.fetch_stage(stage), ref[stage], err_msg=stage)
    # a second pair through the same plan: on CUDA this run replays the captured graph
    left2 = rng.integers(0, 256, shape).astype(np.uint8)
    right2 = np.roll(left2, -2, axis=1)
    plan.upload(left2, right2)
    plan.run()
    ref2 = _run(shape, min_d, num_d, params, left2, right2, "numpy", "cpu")
    np.testing.assert_array_equal(plan.fetch(), ref2["disparity16"])
    np.testing.assert_array_equal(plan.fetch_stage("summed"), ref2["summed"])


@pytest.mark.parametrize("aggregation", ["lanes", "words"])
def test_warp_lanes_on_a_real_pair(warp_target, aggregation):
    """The lanes layouts (shfl, Warp's CUDA default, is lanes by intrinsics) on Tsukuba, every
    stage against numpy (about 10 s each on Warp's CPU blocks)."""
    from hpec.kernels.sgm import _warp

    try:
        left, right, ref = _reference("tsukuba")
    except FileNotFoundError as e:
        pytest.skip(str(e))
    plan = _warp.SGMPlan(warp_target, left.shape, 0, 64, SGMParams(), aggregation=aggregation)
    plan.upload(left, right)
    plan.run()
    _assert_stages_equal(ref, {st: plan.fetch_stage(st) for st in ref})


@pytest.mark.parametrize("num_d, params", [(260, SGMParams()), (136, SGMParams(p2=250, paths=4))])
def test_warp_words_several_words_a_lane(warp_target, rng, num_d, params):
    """The words aggregation with more than 128 disparities (3 and 2 cost words a lane; the
    second in uint16) equals numpy, and refuses path costs past its int32 word indices."""
    from hpec.kernels.sgm import _warp

    shape = (7, num_d + 30)
    left = rng.integers(0, 256, shape).astype(np.uint8)
    right = np.roll(left, -5, axis=1)
    ref = _run(shape, 0, num_d, params, left, right, "numpy", "cpu")
    plan = _warp.SGMPlan(warp_target, shape, 0, num_d, params, aggregation="words")
    assert plan.nw == -(-num_d // 128)
    plan.upload(left, right)
    plan.run()
    np.testing.assert_array_equal(plan.fetch(), ref["disparity16"])
    np.testing.assert_array_equal(plan.fetch_stage("summed"), ref["summed"])
    with pytest.raises(ValueError, match="int32 words"):  # refused before anything is allocated
        _warp.SGMPlan(warp_target, (4096, 4096), 0, 1024, params, aggregation="words")


@pytest.mark.parametrize("min_d", [0, 5, -3])
def test_warp_cost_words(warp_target, rng, min_d):
    """The census cost four disparities a thread, written as uint32 words over the uint8 volume
    (CUDA's default where the count is a multiple of 4), equals numpy's, the border cells too."""
    from hpec.kernels.sgm import _warp

    shape, num_d = (11, 47), 24
    left = rng.integers(0, 256, shape).astype(np.uint8)
    right = np.roll(left, -2, axis=1)
    ref = _run(shape, min_d, num_d, SGMParams(), left, right, "numpy", "cpu")
    plan = _warp.SGMPlan(warp_target, shape, min_d, num_d, SGMParams(), cost_words=True)
    assert plan.cost_words
    plan.upload(left, right)
    plan.run()
    np.testing.assert_array_equal(plan.fetch_stage("cost"), ref["cost"])
    np.testing.assert_array_equal(plan.fetch(), ref["disparity16"])
    with pytest.raises(ValueError, match="multiple of 4"):
        _warp.SGMPlan(warp_target, shape, 0, 22, SGMParams(), cost_words=True)
    with pytest.raises(ValueError, match="census cost's kernel"):
        _warp.SGMPlan(warp_target, shape, 0, 24, SGMParams(cost="ad"), cost_words=True)
    with pytest.raises(ValueError, match="shfl_block must be a multiple of 32"):
        _warp.SGMPlan(warp_target, shape, 0, 24, SGMParams(), shfl_block=48)


def test_warp_tile_aggregation_limits(warp_target):
    from hpec.kernels.sgm import _warp

    with pytest.raises(ValueError, match="at most 1024 disparities"):
        _warp.SGMPlan(warp_target, (8, 1100), 0, 1025, SGMParams(), aggregation="tile")
    with pytest.raises(ValueError, match="at most 1024 disparities"):
        _warp.SGMPlan(warp_target, (8, 1100), 0, 1025, SGMParams(), aggregation="lanes")
    with pytest.raises(ValueError, match="aggregation must be"):
        _warp.SGMPlan(warp_target, (8, 30), 0, 4, SGMParams(), aggregation="warp")
    if not warp_target.is_cuda:
        with pytest.raises(ValueError, match="graph replay needs CUDA"):
            _warp.SGMPlan(warp_target, (8, 30), 0, 4, SGMParams(), graph=True)
    assert _warp.SGMPlan(warp_target, (8, 30), 0, 4, SGMParams()).aggregation == ("words" if warp_target.is_cuda else "line")
    if warp_target.is_cuda:  # auto falls to shfl where words cannot run (a count not a multiple of 4)
        assert _warp.SGMPlan(warp_target, (8, 30), 0, 6, SGMParams()).aggregation == "shfl"


@pytest.mark.parametrize("aggregation", ["tile", "words"])
@pytest.mark.parametrize(
    "shape, min_d, num_d, params",
    [((37, 53), 0, 11, SGMParams()), ((29, 61), 3, 40, SGMParams(adaptive_p2=True)), ((20, 25), -2, 33, SGMParams(paths=4)),
     ((12, 40), 0, 64, SGMParams(cost="ad")), ((9, 70), 1, 64, SGMParams(p2=250)),
     ((11, 37), -3, 20, SGMParams(cost="bt", paths=4, lr_check=False, subpixel=False, median=False)),
     ((7, 150), 2, 136, SGMParams(uniqueness=0.9))],  # 34 cost words: two a lane on lanes 0-16
)
def test_taichi_tile_aggregation(taichi_target, rng, shape, min_d, num_d, params, aggregation):
    """Taichi's CUDA aggregations equal numpy at every stage: "tile" (a block per line, a lane per
    disparity; the CUDA default where words cannot run) and "words" (a warp a line, consecutive
    disparities a lane as 32-bit words, uint8 or uint16 path costs, summed in the selection; a
    multiple of 4 disparities; the CUDA default). Both are CUDA only (block-shared arrays, warp shuffles): the CPU refuses them."""
    from hpec.kernels.sgm import _taichi

    if not taichi_target.is_cuda:
        with pytest.raises(ValueError, match="needs CUDA"):
            _taichi.SGMPlan(taichi_target, shape, min_d, num_d, params, aggregation=aggregation)
        assert _taichi.SGMPlan(taichi_target, shape, min_d, num_d, params).aggregation == "vec"
        return
    if aggregation == "words" and num_d % 4:
        with pytest.raises(ValueError, match="words aggregation needs num_disparities a multiple of 4"):
            _taichi.SGMPlan(taichi_target, shape, min_d, num_d, params, aggregation=aggregation)
        return
    left = rng.integers(0, 256, shape).astype(np.uint8)
    right = np.roll(left, -3, axis=1)
    ref = _run(shape, min_d, num_d, params, left, right, "numpy", "cpu")
    plan = _taichi.SGMPlan(taichi_target, shape, min_d, num_d, params, aggregation=aggregation)
    assert plan.aggregation == aggregation
    assert _taichi.SGMPlan(taichi_target, shape, min_d, num_d, params).aggregation == ("tile" if num_d % 4 else "words")
    if aggregation == "words":
        assert plan.wide == (params.worst_cost + params.p2 > 255)
    plan.upload(left, right)
    plan.run()
    for stage in ref:
        np.testing.assert_array_equal(plan.fetch_stage(stage), ref[stage], err_msg=stage)
    left2 = rng.integers(0, 256, shape).astype(np.uint8)  # a second pair through the same plan
    right2 = np.roll(left2, -2, axis=1)
    plan.upload(left2, right2)
    plan.run()
    ref2 = _run(shape, min_d, num_d, params, left2, right2, "numpy", "cpu")
    np.testing.assert_array_equal(plan.fetch(), ref2["disparity16"])


@pytest.mark.parametrize("aggregation", ["line", "vec"])
@pytest.mark.parametrize(
    "shape, min_d, num_d, params",
    [((21, 70), 0, 32, SGMParams()),  # two whole 16-disparity chunks
     ((25, 66), -3, 40, SGMParams(adaptive_p2=True, uniqueness=0.8)),  # a ragged third chunk
     ((19, 40), 2, 16, SGMParams(cost="bt", paths=4, p1=8, p2=96)),
     # sums past int16 (8 x (255 + 4000)): an int32 S; every right pixel left of min_d + num_d
     ((17, 90), -30, 16, SGMParams(cost="ad", p1=20, p2=4000))],
)
def test_taichi_cpu_aggregations(taichi_target, rng, aggregation, shape, min_d, num_d, params):
    """Both CPU layouts of Taichi's SGM (a scalar line walk; 16-disparity vectors, the CPU
    default) equal numpy at every stage; the vector layout refuses CUDA."""
    from hpec.kernels.sgm import _taichi

    if taichi_target.is_cuda:
        if aggregation == "vec":
            with pytest.raises(ValueError, match="vec aggregation is for the CPU"):
                _taichi.SGMPlan(taichi_target, shape, min_d, num_d, params, aggregation="vec")
        return
    left = rng.integers(0, 256, shape).astype(np.uint8)
    right = np.clip(np.roll(left, -6, axis=1).astype(int) + rng.integers(-6, 7, shape), 0, 255).astype(np.uint8)
    ref = _run(shape, min_d, num_d, params, left, right, "numpy", "cpu")
    plan = _taichi.SGMPlan(taichi_target, shape, min_d, num_d, params, aggregation=aggregation)
    assert plan.aggregation == aggregation
    if aggregation == "vec":
        ti = _taichi.ti  # int16 sums where every sum fits, int32 past them
        assert plan.s.dtype == (ti.i16 if params.summed_cost_max < 2**15 - 1 else ti.i32)
    plan.upload(left, right)
    plan.run()
    _assert_stages_equal(ref, {st: plan.fetch_stage(st) for st in ref})


def test_taichi_vec_aggregation_limit(taichi_target):
    """Past 256 disparities the CPU default is the line walk; asking for vec there is an error."""
    from hpec.kernels.sgm import _taichi

    if taichi_target.is_cuda:
        pytest.skip("the CPU layouts")
    assert _taichi.SGMPlan(taichi_target, (4, 300), 0, 257, SGMParams()).aggregation == "line"
    with pytest.raises(ValueError, match="at most 256 disparities"):
        _taichi.SGMPlan(taichi_target, (4, 300), 0, 257, SGMParams(), aggregation="vec")


def test_taichi_cell_parallel_cost_kernel(taichi_target, rng):
    """Taichi's CUDA cost kernel (a thread per cell) equals numpy; run here on any device."""
    from hpec.kernels.sgm import _taichi

    shape, params = (23, 31), SGMParams()
    left = rng.integers(0, 256, shape).astype(np.uint8)
    right = np.roll(left, -2, axis=1)
    ref = _run(shape, 1, 9, params, left, right, "numpy", "cpu")
    plan = _taichi.SGMPlan(taichi_target, shape, 1, 9, params, aggregation="line")  # the scalar volume layout
    plan._cost_kernel = _taichi._cost_cells
    plan.upload(left, right)
    plan.run()
    np.testing.assert_array_equal(plan.fetch_stage("cost"), ref["cost"])


@pytest.mark.parametrize("shape", [(23, 31), (1, 1), (2, 5), (6, 1)])
def test_taichi_median_kernels(taichi_target, rng, shape):
    """Both Taichi 3x3 medians (a thread a pixel for GPUs, a row a thread for the CPU; a
    median-of-9 network) equal numpy's sort, invalid pixels taking part."""
    from hpec.kernels.sgm import _numpy, _taichi

    ti = _taichi.ti
    a = rng.integers(-40, 1100, shape).astype(np.int16)
    a[rng.random(shape) < 0.2] = -16
    src, dst = ti.ndarray(ti.i16, shape=shape), ti.ndarray(ti.i16, shape=shape)
    src.from_numpy(a)
    for kernel in (_taichi._median3, _taichi._median3_rows):
        dst.from_numpy(np.zeros(shape, np.int16))
        kernel(src, dst)
        np.testing.assert_array_equal(dst.to_numpy(), _numpy.median3(a))


def test_images_written_on_the_device(accel_target, rng):
    """A producer writing the plan's int32 input buffers on the device (as a remap plan does)
    instead of upload() gets the same disparity: Taichi's CPU layout rebuilds its pixel groups."""
    shape, params = (21, 45), SGMParams()
    left = rng.integers(0, 256, shape).astype(np.uint8)
    right = np.roll(left, -4, axis=1)
    ref = _run(shape, 0, 12, params, left, right, "numpy", "cpu")
    plan = make_plan(shape, 0, 12, params, backend=accel_target.backend, device=accel_target.device)
    plan.upload(np.zeros(shape, np.uint8), np.zeros(shape, np.uint8))  # stale content, then written directly
    for buf, img in ((plan.left, left), (plan.right, right)):
        if accel_target.backend == "taichi":
            buf.from_numpy(img.astype(np.int32))
        else:
            import warp as wp

            wp.copy(buf, wp.array(img.astype(np.int32), dtype=wp.int32, device=buf.device))
    plan.run()
    np.testing.assert_array_equal(plan.fetch(), ref["disparity16"])


@pytest.mark.parametrize("params", [SGMParams(), SGMParams(paths=4, cost="ad"), SGMParams(cost="bt", p2=250),
                                    SGMParams(paths=4, lr_check=False, median=False, subpixel=False)])
def test_taichi_words_graph(taichi_target, rng, params):
    """Taichi's words run as one compute graph (CUDA: the layout's only arch) gives the plain
    launches' disparities, winners and right-view winners bit for bit, on two pairs through one
    plan; the default where hpec.kernels.sgm._taichi.WORDS_GRAPH_CHECKED says this test passed."""
    from hpec.kernels.sgm import _taichi

    if not taichi_target.is_cuda:
        pytest.skip("the words layout runs on CUDA only")
    shape, num_d = (37, 90), 64
    plan = _taichi.SGMPlan(taichi_target, shape, 2, num_d, params, aggregation="words")
    assert plan.words_graph == (_taichi.ti.lang.impl.current_cfg().arch in _taichi.WORDS_GRAPH_CHECKED)
    for shift in (3, 5):
        left = rng.integers(0, 256, shape).astype(np.uint8)
        right = np.roll(left, -shift, axis=1)
        got = []
        for graph in (False, True):
            plan.words_graph = graph
            plan.upload(left, right)
            plan.run()
            got.append([plan.fetch(), plan.k.to_numpy(), plan.dr.to_numpy()])
        for a, b, what in zip(*got, ("disparity", "winner", "right winner")):
            np.testing.assert_array_equal(b, a, err_msg=what)
