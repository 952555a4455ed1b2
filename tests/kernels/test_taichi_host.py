"""hpec.kernels._taichi_host: the copies between Taichi ndarrays and numpy that replace Taichi's
slow to_numpy / from_numpy on the CPU give back exactly what went in."""

import numpy as np
import pytest

SHAPES = [(7,), (5000,), (3, 5), (500, 741), (5000, 3), (4097, 2), (4, 6, 5)]
DTYPES = [np.uint8, np.int16, np.int32, np.float32, np.float64]


@pytest.mark.parametrize("shape", SHAPES, ids=str)
@pytest.mark.parametrize("dtype", DTYPES, ids=lambda d: np.dtype(d).name)
def test_round_trip(taichi_target, rng, shape, dtype):
    ti = taichi_target.module
    from hpec.kernels import _taichi_host as host

    x = (rng.integers(-100, 100, size=shape) * 1.25 if np.dtype(dtype).kind == "f"
         else rng.integers(np.iinfo(dtype).min, np.iinfo(dtype).max, size=shape, endpoint=True)).astype(dtype)
    a = ti.ndarray(ti.lang.util.to_taichi_type(np.dtype(dtype)), shape=shape)
    host.from_numpy(a, x)
    np.testing.assert_array_equal(a.to_numpy(), x)  # Taichi's own copy reads what ours wrote
    y = host.to_numpy(a)
    assert y.dtype == x.dtype and y.shape == x.shape
    np.testing.assert_array_equal(y, x)
    host.from_numpy(a, np.flip(x, 0))  # a non-contiguous view is copied, not misread
    np.testing.assert_array_equal(host.to_numpy(a), np.flip(x, 0))


def test_converts_to_the_ndarray_dtype(taichi_target):
    ti = taichi_target.module
    from hpec.kernels import _taichi_host as host

    a = ti.ndarray(ti.i32, shape=(2, 3))
    host.from_numpy(a, np.array([[0, 1, 2], [253, 254, 255]], np.uint8))
    np.testing.assert_array_equal(host.to_numpy(a), [[0, 1, 2], [253, 254, 255]])
    assert host.to_numpy(a).dtype == np.int32


def test_vector_ndarrays_take_taichis_own_copy(taichi_target):
    ti = taichi_target.module
    from hpec.kernels import _taichi_host as host

    v = ti.Vector.ndarray(3, ti.f32, shape=(4,))
    x = np.arange(12, dtype=np.float32).reshape(4, 3)
    host.from_numpy(v, x)
    np.testing.assert_array_equal(host.to_numpy(v), x)


def test_shape_mismatch_is_an_error(taichi_target):
    ti = taichi_target.module
    from hpec.kernels import _taichi_host as host

    a = ti.ndarray(ti.i32, shape=(2, 3))
    with pytest.raises(ValueError, match=r"array of shape \(2, 3\) expected, got \(3, 2\)"):
        host.from_numpy(a, np.zeros((3, 2), np.int32))
