"""Block matching: every stage on Taichi and Warp equals numpy bit for bit; accuracy against StereoBM."""

import functools

import numpy as np
import pytest

from hpec import stereo
from hpec.kernels.bm import STAGES, BMParams, bm_cost, make_plan
from hpec.kernels.sgm.cost import total
from hpec.stereo import to_grey
from hpec.stereo.data import SCENES, load_pair
from hpec.stereo.metrics import evaluate


def _run(shape, min_d, num_d, params, left, right, backend, device):
    plan = make_plan(shape, min_d, num_d, params, backend=backend, device=device)
    plan.upload(left, right)
    plan.run()
    names = STAGES + (("right",) if params.lr_max_diff >= 0 else ())
    return {s: plan.fetch_stage(s) for s in names}


def _assert_equal(ref, got):
    for stage, want in ref.items():
        have = got[stage]
        assert have.dtype == want.dtype and have.shape == want.shape, stage
        assert np.array_equal(have, want), f"stage {stage}: {np.count_nonzero(have != want)} of {want.size} differ"


@pytest.mark.parametrize(
    "shape, min_d, num_d, params, dtype",
    [
        ((37, 53), 0, 11, BMParams(block_size=5), np.uint8),
        ((29, 61), 3, 17, BMParams(block_size=9, lr_max_diff=1, uniqueness_ratio=5), np.uint8),
        ((40, 33), -4, 9, BMParams(block_size=3, prefilter="none", texture_threshold=0), np.uint8),
        ((20, 30), -2, 7, BMParams(block_size=7, prefilter="none", subpixel=False, uniqueness_ratio=0), np.uint16),
        ((11, 13), 0, 3, BMParams(block_size=21), np.uint8),  # window larger than the image
        ((12, 7), -1, 4, BMParams(block_size=5), np.uint8),  # narrower than one 16-pixel group
    ],
)
def test_random_images(accel_target, rng, shape, min_d, num_d, params, dtype):
    top = np.iinfo(dtype).max + 1
    left = rng.integers(0, top, shape).astype(dtype)
    right = np.roll(left, -4, axis=1)
    ref = _run(shape, min_d, num_d, params, left, right, "numpy", "cpu")
    _assert_equal(ref, _run(shape, min_d, num_d, params, left, right, accel_target.backend, accel_target.device))


@functools.lru_cache(maxsize=None)
def _reference(scene):
    pair = load_pair(scene)
    left, right = to_grey(pair.left), to_grey(pair.right)
    return left, right, _run(left.shape, 0, 64, BMParams(block_size=9), left, right, "numpy", "cpu")


@pytest.mark.parametrize("scene", SCENES)
def test_real_pairs(accel_target, scene):
    try:
        left, right, ref = _reference(scene)
    except FileNotFoundError as e:
        pytest.skip(str(e))
    _assert_equal(ref, _run(left.shape, 0, 64, BMParams(block_size=9), left, right, accel_target.backend, accel_target.device))


@pytest.mark.parametrize("scene", SCENES)
def test_bm_not_worse_than_opencv_stereobm(scene):
    import cv2

    try:
        pair = load_pair(scene)
    except FileNotFoundError as e:
        pytest.skip(str(e))
    ours = evaluate(stereo.match(pair.left, pair.right, method="bm", num_disparities=64,
                                 params=BMParams(block_size=9)), pair.gt)
    grey = [cv2.cvtColor(im, cv2.COLOR_RGB2GRAY) for im in (pair.left, pair.right)]
    d = cv2.StereoBM_create(numDisparities=64, blockSize=9).compute(*grey).astype(np.float32) / 16
    d[d <= 0] = np.nan
    theirs = evaluate(d, pair.gt)
    assert ours["bad2_total"] <= theirs["bad2_total"], (ours, theirs)


def test_bm_finds_a_synthetic_shift():
    rng = np.random.default_rng(5)
    base = (rng.random((60, 120)) * 255).astype(np.uint8)
    d = stereo.match(base[:, 10:110], base[:, 16:116], method="bm", num_disparities=16, params=BMParams(block_size=7))
    assert np.nanmedian(d[8:-8, 24:-8]) == pytest.approx(6.0, abs=0.1)


@pytest.mark.parametrize(
    "kw, match",
    [({"block_size": 4}, "block_size must be an odd integer"), ({"block_size": 1}, "block_size must be"),
     ({"prefilter": "sobel"}, "prefilter must be"), ({"prefilter_cap": 0}, "prefilter_cap"),
     ({"texture_threshold": -1}, "texture_threshold"), ({"uniqueness_ratio": -5}, "uniqueness_ratio"),
     ({"lr_max_diff": 1.5}, "lr_max_diff")],
)
def test_bad_params(kw, match):
    with pytest.raises(ValueError, match=match):
        BMParams(**kw)


def test_wrong_params_type_and_overflow_are_refused():
    g = np.zeros((10, 20), np.uint8)
    with pytest.raises(TypeError, match="params for method 'bm' must be BMParams, got SGMParams"):
        stereo.match(g, g, method="bm", num_disparities=4, params=stereo.SGMParams())
    g16 = np.zeros((300, 300), np.uint16)
    with pytest.raises(ValueError, match="overflows int32"):
        stereo.match(g16, g16, method="bm", num_disparities=4, params=BMParams(block_size=255, prefilter="none"))


def test_cost_model():
    a, b = bm_cost(480, 640, 64, BMParams()), bm_cost(480, 640, 128, BMParams())
    for stage in ("column_sums", "row_sums"):  # per cell: twice the disparities, twice the work
        assert b[stage].int_ops == 2 * a[stage].int_ops
    assert b["texture"].int_ops == a["texture"].int_ops  # per pixel only
    assert total(b).int_ops > total(a).int_ops


def test_window_sums_past_two_to_the_thirty(accel_target):
    # Unfiltered uint16 with a 151 px window: every SAD is ~1.5e9 (above 2**30) and the best
    # disparity is often not the first, where a selection seeded with a sentinel picks k = 0.
    h, w, nd = 160, 170, 4
    left = np.full((h, w), 65535, np.uint16)
    right = np.tile(np.maximum(0, 200 - np.arange(w)), (h, 1)).astype(np.uint16)
    params = BMParams(block_size=151, prefilter="none", uniqueness_ratio=0, texture_threshold=0, lr_max_diff=1)
    ref = _run((h, w), 0, nd, params, left, right, "numpy", "cpu")
    big = ref["sad"].min(axis=2) > 2**30  # pixels whose whole window lies inside the image
    assert (ref["sad"].argmin(axis=2)[big] != 0).any()  # where a sentinel-seeded argmin would go wrong
    _assert_equal(ref, _run((h, w), 0, nd, params, left, right, accel_target.backend, accel_target.device))


def test_cost_model_vec_layout():
    """The vec layout (Taichi's CPU bands) has the scalar layout's operations; only images,
    texture and outputs reach DRAM, no volume."""
    from hpec.kernels.bm.cost import bm_cost

    h, w, nd = 480, 640, 128
    px, cells = h * w, h * w * nd
    scalar, vec = bm_cost(h, w, nd, BMParams(block_size=9)), bm_cost(h, w, nd, BMParams(block_size=9), "vec")
    assert total(vec).operations == total(scalar).operations
    assert vec["row_sums"].bytes_min == 0 and vec["select"].bytes_min == 10 * px
    assert total(scalar).bytes_min - total(vec).bytes_min == 16 * cells - 12 * px  # two volumes written, read
    with pytest.raises(ValueError, match="layout must be"):
        bm_cost(h, w, nd, BMParams(), "lanes")


@pytest.mark.parametrize("layout", ["scalar", "vec"])
@pytest.mark.parametrize("params", [BMParams(block_size=5), BMParams(block_size=7, lr_max_diff=1, uniqueness_ratio=5)])
def test_taichi_cpu_layouts(taichi_target, rng, layout, params):
    """Both CPU layouts of Taichi's BM (volumes; fused bands, the CPU default up to 256
    disparities) equal numpy at every stage; the vec layout refuses CUDA and more disparities."""
    from hpec.kernels.bm import _taichi

    shape, min_d, num_d = (31, 47), 1, 13
    if taichi_target.is_cuda:
        if layout == "vec":
            with pytest.raises(ValueError, match="for the CPU"):
                _taichi.BMPlan(taichi_target, shape, min_d, num_d, params, layout="vec")
        return
    assert _taichi.BMPlan(taichi_target, (4, 300), 0, 257, params).layout == "scalar"
    with pytest.raises(ValueError, match="at most 256 disparities"):
        _taichi.BMPlan(taichi_target, (4, 300), 0, 257, params, layout="vec")
    left = rng.integers(0, 256, shape).astype(np.uint8)
    right = np.roll(left, -3, axis=1)
    ref = _run(shape, min_d, num_d, params, left, right, "numpy", "cpu")
    plan = _taichi.BMPlan(taichi_target, shape, min_d, num_d, params, layout=layout)
    assert plan.layout == layout
    plan.upload(left, right)
    plan.run()
    names = STAGES + (("right",) if params.lr_max_diff >= 0 else ())
    _assert_equal(ref, {s: plan.fetch_stage(s) for s in names})
