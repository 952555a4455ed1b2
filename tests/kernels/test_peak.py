import numpy as np
import pytest

from hpec.kernels import peak
from hpec.kernels.peak.cost import fma_chains_cost


@pytest.mark.parametrize("n, iterations", [(1, 1), (5, 3), (1023, 17), (70_001, 40)])
def test_fma_chains_match_float64_reference(target, rng, n, iterations):
    x = (rng.random(n, dtype=np.float32) * 4 - 2).astype(np.float32)
    got = peak.fma_chains(x, iterations, backend=target.backend, device=target.device)
    assert got.dtype == np.float32 and got.shape == (n,)
    want = peak.chains_reference(x, iterations)
    np.testing.assert_allclose(got, want, rtol=peak.RTOL, atol=1e-6)


def test_iteration_count_matters(target, rng):
    # Guards against a kernel that ignores its loop count: 5 and 6 steps give different sums.
    x = rng.random(257, dtype=np.float32)
    a = peak.fma_chains(x, 5, backend=target.backend, device=target.device)
    b = peak.fma_chains(x, 6, backend=target.backend, device=target.device)
    assert np.all(np.abs(a - b) > 1e-4)


def test_benchmark_cases_check_their_results(target):
    from hpec import bench

    cs = peak.cases([target.backend], target.device, n=4096, iterations=8)
    rows = bench.measure(cs, bench.Settings(repeats=2, min_time=0, warmup=0))
    tp = [r for r in rows if r["metric"] == "throughput" and r["backend"] == target.backend]
    impls = sorted(r["impl"] for r in tp)
    # Taichi on the CPU adds the SSE-vector ceiling
    assert impls == (["hpec", "hpec_vec"] if target.backend == "taichi" and not target.is_cuda else ["hpec"])
    assert all(r["unit"] == "GFLOP/s" and r["value"] > 0 for r in tp)


@pytest.mark.parametrize("n, iterations", [(4, 1), (1024, 17), (70_000, 40)])
def test_vec_layout_matches_float64_reference(target, rng, n, iterations):
    if target.backend != "taichi" or target.is_cuda:
        pytest.skip("the vec layout is Taichi's CPU kernel")
    from hpec.kernels.peak import _taichi

    x = (rng.random(n, dtype=np.float32) * 4 - 2).astype(np.float32)
    plan = _taichi.PeakPlan(target, x, iterations, "vec")
    plan.run()
    got = plan.fetch()
    assert got.dtype == np.float32 and got.shape == (n,)
    np.testing.assert_allclose(got, peak.chains_reference(x, iterations), rtol=peak.RTOL, atol=1e-6)
    with pytest.raises(ValueError, match="multiple of 4 elements"):
        _taichi.PeakPlan(target, x[:3], iterations, "vec")
    with pytest.raises(ValueError, match="layout must be 'scalar' or 'vec'"):
        _taichi.PeakPlan(target, x, iterations, "simd")


def test_cost_model():
    c = fma_chains_cost(n=10, iterations=3)
    assert c.ops == {"fma": 10 * 8 * 3, "fadd": 10 * 14}
    assert c.flops == 2 * 240 + 140
    assert c.bytes_min == 80


@pytest.mark.parametrize(
    "x, it, err, match",
    [
        (np.ones(3, np.float64), 4, TypeError, "x must have dtype float32"),
        (np.ones(3, np.float32), 0, ValueError, "iterations must be >= 1"),
        (np.ones(3, np.float32), 2**25, ValueError, "iterations must be >= 1 and <= 16777216"),
        (np.ones(3, np.float32), 2.5, TypeError, "iterations must be an integer"),
        (np.array([np.nan], np.float32), 4, ValueError, "x must be finite"),
        (np.array([1e7], np.float32), 4, ValueError, r"x must lie within \+-1e6"),
        (np.ones(0, np.float32), 4, ValueError, "x must not be empty"),
    ],
)
def test_rejects_bad_input(x, it, err, match):
    with pytest.raises(err, match=match):
        peak.fma_chains(x, it)


def test_large_benchmark_check_samples_but_still_sees_unwritten_output():
    from hpec import bench

    n, it = 2**12, 2**14  # past CHECK_ALL_LIMIT: the check samples
    (case,) = peak.cases(["numpy"], "cpu", n=n, iterations=it)
    good = peak.fma_chains(np.random.default_rng(0).random(n, dtype=np.float32), it)
    case.check(good)
    bad = good.copy()
    bad[n // 2 + 1] = np.nan
    with pytest.raises(AssertionError, match="not written or not finite"):
        case.check(bad)
    wrong = good * np.float32(1.001)
    with pytest.raises(AssertionError):
        case.check(wrong)
    assert isinstance(case, bench.Case)
