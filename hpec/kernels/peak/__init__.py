"""The float32 compute ceiling of the roofline: independent FMA chains per element.

Each element seeds eight chains from its input, steps every chain ``a <- a*0.9 + 0.1`` for
``iterations`` rounds (a contraction, so rounding errors do not grow) and writes their sum.
The chains are independent, so the kernel is bound by FMA issue rate, not latency or memory
(arithmetic intensity 2*8*iterations/8 flop/B).
"""

from __future__ import annotations

import numpy as np

from hpec import backends
from hpec.bench import Case, Work
from hpec.kernels._bench import backend_module, plan_case
from hpec.kernels._checks import check_array, check_count
from hpec.kernels.peak._numpy import chains_reference
from hpec.kernels.peak.cost import CHAINS, fma_chains_cost

__all__ = ["fma_chains", "chains_reference", "default_workload", "cases", "fma_chains_cost", "CHAINS"]

# float32 against the float64 recurrence: a few ulp per step, damped by the 0.9 contraction.
RTOL = 1e-5
MAX_ITERATIONS = 2**24
CHECK_ALL_LIMIT = 2**25  # element-steps up to which a benchmark checks every element
CHECK_SAMPLE = 4096


def _check_x(x) -> np.ndarray:
    x = check_array("x", x, dtype=np.float32, ndim=1)
    if np.abs(x).max() > 1e6:
        raise ValueError(f"x must lie within +-1e6 (the chains are scaled for moderate values), got max |x| = {np.abs(x).max():g}")
    return x


def fma_chains(x: np.ndarray, iterations: int, *, backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    """Run the FMA-chain kernel.

    Args:
        x: float32 array (n,), finite, |x| <= 1e6.
        iterations: steps per chain, 1 .. 2**24.
        backend, device: where to run (see :mod:`hpec.backends`).

    Returns:
        float32 array (n,): the sum of the eight chains for each element.
    """
    x = _check_x(x)
    iterations = check_count("iterations", iterations, maximum=MAX_ITERATIONS)
    rt = backends.get_runtime(backend, device)
    plan = backend_module(__name__, rt.backend).PeakPlan(rt, x, iterations)
    plan.run()
    return plan.fetch()


def default_workload(device: str) -> tuple[int, int]:
    """(elements, iterations): enough threads to fill a GPU; on a CPU a job numpy finishes in ~10 ms."""
    if backends.parse_device(device)[0] == "cuda":
        return 2**22, 4096
    return 2**16, 128


def cases(
    backends_: list[str],
    device: str,
    n: int | None = None,
    iterations: int | None = None,
    *,
    anchor: str | None = "numpy",
    seed: int = 0,
) -> list[Case]:
    """Benchmark cases for each backend on ``device``, all on the same workload.

    On the CPU the numpy reference is the anchor (``speedup_vs_numpy``), added when absent.
    On a GPU there is no anchor: numpy would need minutes for the GPU's workload, and no GPU
    peer is a dependency; the GPU figure is read against the card's datasheet FP32 rate.
    """
    dn, di = default_workload(device)
    n = check_count("n", n if n is not None else dn)
    iterations = check_count("iterations", iterations if iterations is not None else di, maximum=MAX_ITERATIONS)
    rng = np.random.default_rng(seed)
    x = rng.random(n, dtype=np.float32)
    # The float64 reference costs n * iterations * 8 steps on the host (minutes for the GPU
    # workload), so large jobs are checked on a random sample of elements, plus the first
    # and last; every element must have been written (the output starts as NaN).
    if n * iterations <= CHECK_ALL_LIMIT:
        idx = np.arange(n)
    else:
        idx = np.unique(np.concatenate([[0, n - 1], rng.integers(0, n, CHECK_SAMPLE)]))
    expected = chains_reference(x[idx], iterations)

    def check(out_):
        assert out_.shape == (n,), f"output shape {out_.shape}, expected ({n},)"
        assert np.isfinite(out_).all(), f"{np.count_nonzero(~np.isfinite(out_))} element(s) not written or not finite"
        np.testing.assert_allclose(out_[idx], expected, rtol=RTOL, atol=0)

    on_cpu = backends.parse_device(device)[0] == "cpu"
    use_anchor = on_cpu and (anchor == "numpy" or "numpy" in backends_)
    targets = [b for b in backends_ if b != "numpy"]
    if use_anchor or "numpy" in backends_:
        targets.insert(0, "numpy")
    cost = fma_chains_cost(n, iterations)
    out = []
    for backend in targets:
        rt = backends.get_runtime(backend, device)
        # Taichi on the CPU also as 4-lane SSE vectors ("hpec_vec"): the SIMD ceiling, which the
        # study's roofline takes (the larger) for the vectorised kernels' rows
        layouts = ["scalar"] + (["vec"] if backend == "taichi" and not rt.is_cuda and n % 4 == 0 else [])
        for layout in layouts:
            out.append(
                plan_case(
                    kernel="peak_fma",
                    rt=rt,
                    impl="hpec" if layout == "scalar" else "hpec_vec",
                    workload=f"n={n} x {iterations} iterations x {CHAINS} chains",
                    make_plan=lambda rt=rt, kw=({"layout": layout} if layout == "vec" else {}):
                    backend_module(__name__, rt.backend).PeakPlan(rt, x, iterations, **kw),
                    work=[Work("throughput", cost.flops / 1e9, "GFLOP/s")],
                    params={"n": n, "iterations": iterations, "chains": CHAINS, "flops_per_run": cost.flops, "layout": layout},
                    check=check,
                    anchor=(backend == "numpy" and use_anchor and anchor == "numpy"),
                )
            )
    return out
