"""The Taichi ray set-up's float32 rounding equals numpy's float32 cast: ``_r32_bits`` (integer
operations on a float64's bits, so that no compiler pass narrows the arithmetic around it to
float ops; what ``_r32`` is on GPUs) on every device, and ``_r32`` as the device compiles it."""

import numpy as np


def test_r32_rounds_as_float32(taichi_target, rng):
    from hpec.kernels.raycast import _taichi as T

    ti = T.ti
    ties = rng.standard_normal(20000).astype(np.float32).astype(np.float64)
    ties += np.ldexp(1.0, -25) * np.sign(rng.standard_normal(ties.size)) * np.abs(ties)  # half an ulp off: ties and near ties
    x = np.concatenate([rng.normal(0, 10, 50000), rng.normal(0, 1e-30, 1000), ties, rng.normal(0, 1e37, 1000),
                        [0.0, -0.0, 1.5, 2.0**-126, 2.0**-127, 3e38, 4e38, -7.25, 1 + 2**-24, 1 + 3 * 2**-24,
                         1 + 2**-24 + 2**-40, np.inf, -np.inf]])
    a, b = ti.ndarray(ti.f64, shape=x.shape), ti.ndarray(ti.f64, shape=x.shape)
    a.from_numpy(x)

    @ti.kernel
    def bits(a: ti.types.ndarray(dtype=ti.f64, ndim=1), b: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(a.shape[0]):
            b[i] = T._r32_bits(a[i])

    @ti.kernel
    def default(a: ti.types.ndarray(dtype=ti.f64, ndim=1), b: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in range(a.shape[0]):
            b[i] = T._r32(a[i])

    with np.errstate(over="ignore"):
        want = x.astype(np.float32).astype(np.float64)
    for run in (bits, default):
        run(a, b)
        np.testing.assert_array_equal(b.to_numpy(), want)
    assert T._round_by_bits() == (ti.lang.impl.current_cfg().arch != ti.x64)
