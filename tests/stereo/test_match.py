import numpy as np
import pytest

from hpec import stereo
from hpec.kernels.sgm import SGMParams, sgm_cost, total
from hpec.stereo.data import SCENES, load_pair
from hpec.stereo.metrics import evaluate

ANCHOR_SGBM_HH = dict(minDisparity=0, blockSize=5, P1=8 * 25, P2=32 * 25, disp12MaxDiff=1, preFilterCap=0,
                      uniquenessRatio=10, speckleWindowSize=100, speckleRange=2)


def _pair(scene):
    try:
        return load_pair(scene)
    except FileNotFoundError as e:
        pytest.skip(str(e))


@pytest.mark.parametrize("scene", SCENES)
def test_sgm_beats_opencv_sgbm_hh_on_bad2_total(scene):
    import cv2

    cv2.setNumThreads(2)
    pair = _pair(scene)
    ours = evaluate(stereo.match(pair.left, pair.right, num_disparities=64), pair.gt)
    grey = [cv2.cvtColor(im, cv2.COLOR_RGB2GRAY) for im in (pair.left, pair.right)]
    sgbm = cv2.StereoSGBM_create(numDisparities=64, mode=cv2.STEREO_SGBM_MODE_HH, **ANCHOR_SGBM_HH)
    d = sgbm.compute(*grey).astype(np.float32) / 16
    d[d <= 0] = np.nan
    theirs = evaluate(d, pair.gt)
    assert ours["bad2_total"] <= theirs["bad2_total"], (ours, theirs)
    assert ours["bad2_valid"] < 10.0 and ours["density"] > 85.0, ours


def test_match_on_a_synthetic_shift():
    # A textured plane shifted by 7 px: every checked pixel away from the border finds 7.
    rng = np.random.default_rng(3)
    base = (rng.random((60, 120)) * 255).astype(np.uint8)
    left, right = base[:, 10:110], base[:, 17:117]
    d = stereo.match(left, right, num_disparities=16)
    inner = d[5:-5, 25:-5]
    assert np.nanmedian(inner) == pytest.approx(7.0, abs=0.1)
    assert np.mean(np.abs(inner - 7) < 0.5) > 0.95


def test_colour_and_grey_give_the_same_result():
    import cv2

    pair = _pair("tsukuba")
    a = stereo.match(pair.left, pair.right, num_disparities=16)
    grey = [cv2.cvtColor(im, cv2.COLOR_RGB2GRAY) for im in (pair.left, pair.right)]
    b = stereo.match(*grey, num_disparities=16)
    np.testing.assert_array_equal(a, b)
    assert a.dtype == np.float32 and a.shape == pair.gt.shape


def test_min_disparity_shifts_the_range():
    rng = np.random.default_rng(4)
    base = (rng.random((50, 100)) * 255).astype(np.uint8)
    left, right = base[:, 0:80], base[:, 12:92]  # true disparity 12
    d = stereo.match(left, right, num_disparities=8, min_disparity=8)
    assert np.nanmedian(d[5:-5, 25:-5]) == pytest.approx(12.0, abs=0.1)
    assert np.nanmin(d) >= 8 - 0.5 and np.nanmax(d) <= 15 + 0.5


G = np.zeros((10, 20), np.uint8)


@pytest.mark.parametrize(
    "left, right, kw, err, match",
    [
        (G, G[:, :19], {}, ValueError, r"left and right must have the same shape, got \(10, 20\) and \(10, 19\)"),
        (G.astype(np.float32), G, {}, TypeError, "left must be uint8 or uint16, got float32"),
        (G, G.astype(np.uint16), {}, TypeError, "same dtype"),
        (G[None, None], G, {}, ValueError, "left must be 2-D"),
        (np.zeros((10, 20, 2), np.uint8), G, {}, ValueError, r"3-D \(H, W, 1\|3\|4\)"),
        (np.zeros((0, 20), np.uint8), G, {}, ValueError, "left must not be empty"),
        ([[1, 2]], G, {}, TypeError, "left must be a numpy array"),
        (G, G, {"num_disparities": 0}, ValueError, "num_disparities must be >= 1"),
        (G, G, {"num_disparities": 20}, ValueError, "num_disparities must be < image width 20"),
        (G, G, {"num_disparities": 4.0}, TypeError, "num_disparities must be an integer"),
        (G, G, {"min_disparity": 25}, ValueError, "min_disparity must lie within"),
        (G, G, {"method": "census"}, ValueError, "method must be one of sgm"),
        (G, G, {"backend": "cupy"}, ValueError, "backend must be one of"),
        (G, G, {"device": "gpu"}, ValueError, "device must be"),
        (G, G, {"params": {"p1": 3}}, TypeError, "params for method 'sgm' must be SGMParams"),
    ],
)
def test_bad_input(left, right, kw, err, match):
    kw = {"num_disparities": 4, **kw}
    with pytest.raises(err, match=match):
        stereo.match(left, right, **kw)


@pytest.mark.parametrize(
    "kw, match",
    [({"census_width": 8}, "census_width must be an odd integer"), ({"census_height": 1}, "census_height must be an odd"),
     ({"census_width": 11, "census_height": 7}, "more than 64"), ({"p1": 20, "p2": 10}, "p1 <= p2"),
     ({"paths": 6}, "paths must be 4 or 8"), ({"uniqueness": 0}, "uniqueness must be in"), ({"lr_max_diff": -1}, "lr_max_diff")],
)
def test_bad_params(kw, match):
    with pytest.raises(ValueError, match=match):
        SGMParams(**kw)


def test_cost_model_scales_with_the_volume():
    a = total(sgm_cost(480, 640, 64, SGMParams()))
    b = total(sgm_cost(480, 640, 128, SGMParams()))
    assert 1.9 < b.int_ops / a.int_ops < 2.0 and 1.9 < b.bytes_min / a.bytes_min < 2.0
    four = total(sgm_cost(480, 640, 64, SGMParams(paths=4)))
    assert four.int_ops < a.int_ops
    assert sgm_cost(480, 640, 64, SGMParams())["cost"].bytes_min == 2 * 480 * 640 * 8 + 480 * 640 * 64


def test_bt_cost_by_hand():
    from hpec.kernels.sgm._numpy import intensity_cost

    # Left row 10 20 30 40, right row 10 25 30 40: at x = 1, d = 0 the right pixel's range over
    # its half-way neighbours is [17.5, 27.5], so BT = max(0, 17.5 - 20, 20 - 27.5) = 0 from the
    # left; AD is 5.
    left = np.array([[10, 20, 30, 40]], np.uint8)
    right = np.array([[10, 25, 30, 40]], np.uint8)
    assert intensity_cost(left, right, 0, 1, "ad")[0, 1, 0] == 5
    assert intensity_cost(left, right, 0, 1, "bt")[0, 1, 0] == 0
    # A step the half pixels cannot explain: left 0 0 0, right 0 100 0 -> d_LR = 100 - 50 = 50
    # from the left's view, d_RL = 100 - 0 = 100 from the right's; BT = min = 50.
    left = np.array([[0, 0, 0]], np.uint8)
    right = np.array([[0, 100, 0]], np.uint8)
    assert intensity_cost(left, right, 0, 1, "bt")[0, 1, 0] == 50
    assert intensity_cost(left, right, 1, 1, "ad")[0, 0, 0] == 255  # x - d outside the right image


def test_ad_bt_need_uint8():
    g16 = np.zeros((10, 20), np.uint16)
    with pytest.raises(TypeError, match="SGM cost 'bt' needs uint8 images"):
        stereo.match(g16, g16, num_disparities=4, params=SGMParams(cost="bt"))
    with pytest.raises(ValueError, match="cost must be one of census, ad, bt"):
        SGMParams(cost="sad")


def test_cost_model_lanes_layout():
    """The lanes layout moves each path's L once (uint8 for census 9x7 + P2 120, uint16 for the
    intensity cost) and never stores S, instead of S read and written per path."""
    h, w, nd = 480, 640, 128
    px, cells = h * w, h * w * nd
    line = sgm_cost(h, w, nd, SGMParams())
    lanes = sgm_cost(h, w, nd, SGMParams(), "lanes")
    assert lanes["aggregate"].bytes_min == 8 * (cells + cells) and lanes["select"].bytes_min == 8 * cells + 6 * px
    assert lanes["lr_check"].ops["atomic_min"] == cells
    assert total(lanes).bytes_min < total(line).bytes_min / 3
    assert sgm_cost(h, w, nd, SGMParams(cost="ad"), "lanes")["select"].bytes_min == 8 * 2 * cells + 6 * px
    with pytest.raises(ValueError, match="aggregation must be"):
        sgm_cost(h, w, nd, SGMParams(), "warp")


def test_cost_model_vec_layout():
    """The vec layout (Taichi CPU) has the line walk's operations with int16 summed costs where
    every sum fits (8 paths x (63 + 120) here), int32 past that (8 x (255 + 4000))."""
    h, w, nd = 480, 640, 64
    px, cells = h * w, h * w * nd
    line, vec = sgm_cost(h, w, nd, SGMParams()), sgm_cost(h, w, nd, SGMParams(), "vec")
    assert total(vec).operations == total(line).operations
    assert vec["aggregate"].bytes_min == 8 * (cells + 4 * cells) and line["aggregate"].bytes_min == 8 * (cells + 8 * cells)
    assert vec["select"].bytes_min == 2 * cells + 6 * px
    wide = SGMParams(cost="ad", p2=4000)
    assert sgm_cost(h, w, nd, wide, "vec")["aggregate"].bytes_min == sgm_cost(h, w, nd, wide)["aggregate"].bytes_min
