"""hpec.kernels.remap: rectification on the device, bit for bit OpenCV's remap on every backend."""

import numpy as np
import pytest

from hpec.backends import to_host
from hpec.kernels import remap as R


@pytest.mark.parametrize("shape, reach", [((37, 53), 40), ((60, 80), 2), ((5, 7), 1)])
def test_random_maps_equal_opencv(target, rng, shape, reach):
    """Maps reaching past every border (constant 0 there), fractional positions anywhere."""
    import cv2

    h, w = shape
    img = rng.integers(0, 256, shape).astype(np.uint8)
    mx = rng.uniform(-reach, w + reach, (h + 4, w + 9)).astype(np.float32)
    my = rng.uniform(-reach, h + reach, (h + 4, w + 9)).astype(np.float32)
    mx[0, :5] = np.arange(5, dtype=np.float32)  # whole-pixel positions: a, b = 0
    want = cv2.remap(img, mx, my, cv2.INTER_LINEAR)
    got = R.remap(img, mx, my, backend=target.backend, device=target.device)
    assert got.dtype == np.uint8 and np.array_equal(got, want)


def test_euroc_rectification_equals_opencv(target, shared_data):
    """The EuRoC frames through their rectification maps, as the SLAM pipeline rectifies them;
    and into a stereo plan's int32 input buffer on the device."""
    import cv2

    from hpec.stereo import geometry as g

    mav0 = shared_data("euroc_v1_01") / "mav0"
    rect = g.Rectifier(g.load_euroc(mav0))
    for cam, (mx, my) in zip(("cam0", "cam1"), rect.maps):
        img = cv2.imread(str(sorted((mav0 / cam / "data").glob("*.png"))[0]), cv2.IMREAD_GRAYSCALE)
        p = R.plan(img.shape, mx, my, backend=target.backend, device=target.device)
        p.upload(img)
        p.run()
        want = cv2.remap(img, mx, my, cv2.INTER_LINEAR)
        assert np.array_equal(p.fetch(), want), cam
        if target.backend != "numpy":
            from hpec import stereo

            sp = stereo.make_plan("sgm", want.shape, 0, 16, stereo.SGMParams(), backend=target.backend,
                                  device=target.device)
            p.run(dst=sp.left)
            assert np.array_equal(to_host(sp.left), want.astype(np.int32))


def test_bad_input(target):
    m = np.zeros((4, 5), np.float32)
    with pytest.raises(TypeError, match="float32"):
        R.plan((4, 5), m.astype(np.float64), m)
    with pytest.raises(ValueError, match="one shape"):
        R.plan((4, 5), m, m[:3])
    with pytest.raises(ValueError, match="finite"):
        R.plan((4, 5), np.full((4, 5), np.nan, np.float32), m)
    with pytest.raises(ValueError, match="2\\^22"):
        R.plan((4, 5), np.full((4, 5), 1e8, np.float32), m)
    with pytest.raises(ValueError, match="src_shape"):
        R.plan((0, 5), m, m)
    p = R.plan((4, 5), m, m, backend=target.backend, device=target.device)
    with pytest.raises(ValueError, match="uint8"):
        p.upload(np.zeros((4, 5), np.uint16))
    with pytest.raises(ValueError, match="uint8"):
        p.upload(np.zeros((5, 4), np.uint8))
    with pytest.raises(ValueError, match="dst"):
        p.run(dst=np.zeros((3, 3), np.int32))
    with pytest.raises(ValueError, match="uint8"):
        R.remap(np.zeros((4, 5), np.float32), m, m)
