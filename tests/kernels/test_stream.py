import numpy as np
import pytest

from hpec.kernels import stream
from hpec.kernels.stream.cost import stream_cost


@pytest.mark.parametrize("n", [1, 7, 4097, 1_000_003])
def test_triad_matches_reference(target, rng, n):
    b = (rng.random(n, dtype=np.float32) + 1).astype(np.float32)
    c = (rng.random(n, dtype=np.float32) + 1).astype(np.float32)
    s = float(rng.uniform(0.5, 4.0))
    got = stream.triad(b, c, s, backend=target.backend, device=target.device)
    assert got.dtype == np.float32 and got.shape == (n,)
    want = b.astype(np.float64) + np.float32(s) * c.astype(np.float64)
    np.testing.assert_allclose(got, want, rtol=stream.RTOL, atol=0)
    # The numpy reference, rounded twice, and the backend agree within the same bound.
    np.testing.assert_allclose(got, stream.triad(b, c, s), rtol=2 * stream.RTOL, atol=0)


@pytest.mark.parametrize("n", [1, 33, 1_000_003])
def test_copy_is_exact(target, rng, n):
    b = rng.standard_normal(n).astype(np.float32)
    got = stream.copy(b, backend=target.backend, device=target.device)
    np.testing.assert_array_equal(got, b)


def test_benchmark_cases_check_their_results(target):
    from hpec import bench

    cs = stream.cases("triad", [target.backend], target.device, n=10_001)
    rows = bench.measure(cs, bench.Settings(repeats=2, min_time=0, warmup=0))
    bw = [r for r in rows if r["metric"] == "bandwidth" and r["backend"] == target.backend]
    assert len(bw) == 1 and bw[0]["unit"] == "GB/s" and bw[0]["value"] > 0
    if target.backend != "numpy":
        assert any(r["metric"] == "speedup_vs_numpy" for r in rows)


def test_cost_model():
    assert stream_cost("triad", 10).bytes_min == 120
    assert stream_cost("triad", 10).flops == 20
    assert stream_cost("copy", 10).bytes_min == 80
    assert stream_cost("copy", 10).flops == 0
    with pytest.raises(ValueError, match="op must be one of"):
        stream_cost("scale", 10)


def test_default_size_exceeds_last_level_cache():
    from hpec import system

    n = stream.default_size("cpu")
    llc = system.last_level_cache_bytes()
    if llc:
        assert 3 * 4 * n >= 4 * llc
    assert stream.default_size("cuda") * 4 >= 10 * 50 * 2**20  # H100 L2: 50 MiB


@pytest.mark.parametrize(
    "b, c, s, err, match",
    [
        (np.ones(3, np.float64), np.ones(3, np.float32), 1.0, TypeError, "b must have dtype float32, got float64"),
        ([1.0, 2.0], np.ones(2, np.float32), 1.0, TypeError, "b must be a numpy array"),
        (np.ones((2, 2), np.float32), np.ones(4, np.float32), 1.0, ValueError, r"b must be 1-D, got shape \(2, 2\)"),
        (np.ones(3, np.float32), np.ones(4, np.float32), 1.0, ValueError, r"b, c must have the same shape, got b \(3,\) and c \(4,\)"),
        (np.ones(0, np.float32), np.ones(0, np.float32), 1.0, ValueError, "b must not be empty"),
        (np.array([1, np.nan], np.float32), np.ones(2, np.float32), 1.0, ValueError, r"b must be finite, got 1 NaN/inf"),
        (np.ones(2, np.float32), np.array([np.inf, 1], np.float32), 1.0, ValueError, "c must be finite"),
        (np.ones(2, np.float32), np.ones(2, np.float32), float("nan"), ValueError, "scalar must be finite"),
        (np.ones(2, np.float32), np.ones(2, np.float32), "3", TypeError, "scalar must be a real number"),
    ],
)
def test_triad_rejects_bad_input(b, c, s, err, match):
    with pytest.raises(err, match=match):
        stream.triad(b, c, s)


def test_unknown_backend_and_device_are_rejected():
    b = np.ones(4, np.float32)
    with pytest.raises(ValueError, match="backend must be one of numpy, taichi, warp, got 'cupy'"):
        stream.triad(b, b, 1.0, backend="cupy")
    with pytest.raises(ValueError, match="device must be 'cpu', 'cuda' or 'cuda:N', got 'gpu'"):
        stream.triad(b, b, 1.0, device="gpu")


def test_numpy_cases_on_a_gpu_are_refused():
    from hpec import backends

    with pytest.raises(backends.BackendUnavailable, match="numpy runs on the CPU only"):
        stream.cases("triad", ["numpy"], "cuda", n=16)
