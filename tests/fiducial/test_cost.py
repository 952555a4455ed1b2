"""The fiducial frame's cost model (the trade study's fiducial workloads): its counts come from
the frame, it scales with the pixels searched, and it rejects what is not a frame's work."""

import numpy as np
import pytest

from fiducial_nav import cost
from fiducial_nav.detect import MarkerTracker, detect

from conftest import view


def _work(**kw):
    base = dict(threshold_px=1000, label_px=800, runs=100, label_rows=40, refine_px=600, refine_rows=60,
                undistort_passes=6, haralick_iterations=2, gauss_newton_steps=4)
    return cost.FrameWork(**{**base, **kw})


def test_runs_counts_runs_row_by_row():
    m = np.array([[0, 0, 1, 1, 0], [1, 1, 1, 1, 1], [0, 1, 0, 1, 0]], np.uint8)
    assert cost._runs(m) == 3 + 1 + 5
    assert cost._runs(np.zeros((0, 4), np.uint8)) == 0


def test_stages_scale_with_the_work():
    a, b = cost.frame_cost(_work()), cost.frame_cost(_work(threshold_px=2000, label_px=1600, runs=200))
    assert b["threshold"].int_ops == 2 * a["threshold"].int_ops and b["threshold"].bytes_min == 2000
    assert b["label"].int_ops == 2 * a["label"].int_ops
    assert b["mekf"].flops == a["mekf"].flops > 20000  # dense 12x12 products, whatever the image
    more = cost.frame_cost(_work(gauss_newton_steps=5, haralick_iterations=3))
    assert more["gauss_newton"].flops == 5 * a["gauss_newton"].flops / 4
    assert more["haralick"].flops > a["haralick"].flops
    t = cost.total(a)
    assert t.flops == sum(c.flops for c in a.values()) and t.bytes_min == sum(c.bytes_min for c in a.values())


@pytest.mark.parametrize("bad", [dict(runs=-1), dict(label_px=1.5), dict(refine_px=True), dict(threshold_px=None)])
def test_framework_rejects_what_is_not_a_count(bad):
    with pytest.raises(ValueError, match="whole number"):
        _work(**bad)


def test_frame_work_measures_the_searched_region(goggles_cam, ccc):
    from fiducial_nav.pose import estimate_pose
    from fiducial_nav.render import Imaging, render_target

    R, t = view(1.2, 15)
    img = render_target(goggles_cam, ccc, R, t, imaging=Imaging(blur=1.0, noise=2.0), rng=np.random.default_rng(3))
    d = detect(img, ccc)
    assert d.ok
    p = estimate_pose(d.centres, goggles_cam, ccc)
    kw = dict(camera=goggles_cam, target=ccc, warm=(p.R, p.t))
    full = cost.frame_work(img, d, "full", **kw)
    assert full.threshold_px == full.label_px == 640 * 480 and full.label_rows == 480
    mt = MarkerTracker(ccc)
    wins = mt.windows(img.shape, d.centres, d.radii)
    mk = cost.frame_work(img, d, "markers", tracker=mt, **kw)
    assert mk.label_px == int(np.prod(wins[:, 2:] - wins[:, :2], axis=1).sum())
    u0, v0, u1, v1 = mt.threshold_box(img.shape, wins)
    assert mk.threshold_px == (u1 - u0) * (v1 - v0) < full.threshold_px
    roi = cost.frame_work(img, d, "roi", **kw)
    assert roi.threshold_px == roi.label_px < full.label_px and roi.runs < full.runs
    # the same markers refined, the same pose iterations, whatever the search
    assert mk.refine_px == roi.refine_px == full.refine_px > 0
    assert 1 <= full.undistort_passes <= 100 and 1 <= full.gauss_newton_steps <= 4 and full.haralick_iterations <= 2
    assert cost.total(cost.frame_cost(full)).int_ops > cost.total(cost.frame_cost(mk)).int_ops
    with pytest.raises(ValueError, match="search must be"):
        cost.frame_work(img, d, "everywhere", **kw)
    with pytest.raises(ValueError, match="'ok' Detection"):
        cost.frame_work(img, detect(np.zeros((480, 640), np.uint8), ccc), "full", **kw)


def test_narrow_share_counts_the_stages_of_few_threads():
    st = cost.frame_cost(_work())
    ops = {k: c.operations for k, c in st.items()}
    assert cost.narrow_share(st) == pytest.approx(1 - ops["threshold"] / sum(ops.values()))
    assert cost.narrow_share(st, width=1) == pytest.approx(
        sum(ops[k] for k in ("bias", "undistort", "haralick", "gauss_newton", "mekf")) / sum(ops.values()))


def test_cost_operations_counts_every_kind():
    from hpec.kernels._cost import Cost

    c = Cost(ops={"fma": 2, "fadd": 1, "int_add": 3, "int_cmp": 1, "fcmp": 4})
    assert c.operations == 2 * 2 + 1 + 3 + 1 + 4 == c.flops + c.int_ops + 4
