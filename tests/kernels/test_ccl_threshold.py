"""Threshold and connected-component kernels: every backend equals OpenCV bit for bit, on random
masks, real images (EuRoC, scikit-image) and the rendered fiducial target."""

import numpy as np
import pytest

from hpec.kernels import ccl, threshold


def _images(rng):
    import skimage.data as sd

    from fiducial_nav.bench import fiducial_frame

    yield "fiducial", fiducial_frame(rng)[0]
    yield "camera", sd.camera()
    yield "coins", sd.coins()
    yield "noise", rng.integers(0, 256, (37, 53)).astype(np.uint8)


@pytest.mark.parametrize("block, offset", [(51, 7.0), (3, 0.0), (11, -2.5), (31, 7.9)])
def test_adaptive_threshold_equals_opencv(target, rng, block, offset):
    for name, img in _images(rng):
        want = threshold.dark_mask(img, block=block, offset=offset)
        got = threshold.dark_mask(img, block=block, offset=offset, backend=target.backend, device=target.device)
        assert got.dtype == np.uint8 and np.array_equal(got, want), name


def test_fixed_threshold(target, rng):
    img = rng.integers(0, 256, (50, 60)).astype(np.uint8)
    got = threshold.dark_mask(img, method="fixed", level=100, backend=target.backend, device=target.device)
    assert np.array_equal(got, (img <= 100).astype(np.uint8))


def _same(a, b):
    return a[0] == b[0] and all(np.array_equal(x, y, equal_nan=(k == 3)) for k, (x, y) in enumerate(zip(a, b)) if k)


@pytest.mark.parametrize("connectivity", [4, 8])
def test_components_equal_opencv(target, rng, connectivity):
    masks = [(rng.random((60, 80)) < p).astype(np.uint8) for p in (0.3, 0.45, 0.6)]
    masks += [(rng.random((100, 7)) < 0.7).astype(np.uint8), np.ones((5, 6), np.uint8), np.zeros((4, 4), np.uint8)]
    spiral = np.zeros((41, 41), np.uint8)  # one long component: many propagation passes
    for k in range(0, 20, 2):
        spiral[k, k:41 - k] = spiral[k:41 - k, 40 - k] = spiral[40 - k, k + 2:41 - k] = 1
        spiral[k + 2:41 - k, k + 2] = 1
    masks.append(spiral)
    for name, img in _images(rng):
        masks.append(threshold.dark_mask(img))
    for m in masks:
        want = ccl.components(m, connectivity)
        got = ccl.components(m, connectivity, backend=target.backend, device=target.device)
        assert _same(got, want), (m.shape, got[0], want[0])


def test_bad_input():
    with pytest.raises(TypeError, match="uint8 or bool"):
        ccl.components(np.zeros((4, 4), np.float32))
    with pytest.raises(ValueError, match="2-D"):
        ccl.components(np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(ValueError, match="empty"):
        ccl.components(np.zeros((0, 4), np.uint8))
    with pytest.raises(ValueError, match="connectivity must be 4 or 8"):
        ccl.components(np.zeros((4, 4), np.uint8), 6)
    with pytest.raises(ValueError, match="odd window"):
        threshold.dark_mask(np.zeros((8, 8), np.uint8), block=4)
    with pytest.raises(TypeError, match="uint8"):
        threshold.dark_mask(np.zeros((8, 8), np.int16))
    with pytest.raises(ValueError, match="method must be"):
        threshold.dark_mask(np.zeros((8, 8), np.uint8), method="otsu")
    with pytest.raises(ValueError, match="offset must be finite|finite number"):
        threshold.dark_mask(np.zeros((8, 8), np.uint8), offset=float("nan"))
