"""STREAM copy and triad (McCalpin), float32: the memory-bandwidth ceiling of the roofline.

``triad(b, c, s)`` returns ``b + s*c``; ``copy(b)`` returns a copy made by a kernel. Both run
on any backend; :func:`cases` builds the benchmark cases `hpec bench stream` times.
"""

from __future__ import annotations

import numpy as np

from hpec import backends, system
from hpec.bench import Case, Work
from hpec.kernels._bench import backend_module, plan_case
from hpec.kernels._checks import check_array, check_count, check_same_shape, check_scalar
from hpec.kernels.stream.cost import OPS, stream_cost

__all__ = ["OPS", "triad", "copy", "default_size", "cases", "stream_cost"]

DEFAULT_SCALAR = 3.0
# Triad rounds once (FMA) or twice (mul, add) depending on the backend: with b, c and s
# positive there is no cancellation, so results agree within a few ulp.
RTOL = 4e-7


def _plan(op: str, b: np.ndarray, c: np.ndarray, scalar: float, backend: str, device: str):
    rt = backends.get_runtime(backend, device)
    return backend_module(__name__, rt.backend).StreamPlan(rt, op, b, c, scalar)


def triad(b: np.ndarray, c: np.ndarray, scalar: float, *, backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    """STREAM triad ``a = b + scalar * c``.

    Args:
        b, c: float32 arrays of shape (n,), finite, same shape.
        scalar: a finite real number (used as float32).
        backend: ``numpy``, ``taichi`` or ``warp``.
        device: ``cpu``, ``cuda`` or ``cuda:N``.

    Returns:
        float32 array of shape (n,).
    """
    b = check_array("b", b, dtype=np.float32, ndim=1)
    c = check_array("c", c, dtype=np.float32, ndim=1)
    check_same_shape(b=b, c=c)
    s = check_scalar("scalar", scalar)
    plan = _plan("triad", b, c, s, backend, device)
    plan.run()
    return plan.fetch()


def copy(b: np.ndarray, *, backend: str = "numpy", device: str = "cpu") -> np.ndarray:
    """STREAM copy ``a = b`` done by a kernel. ``b``: float32 (n,), finite."""
    b = check_array("b", b, dtype=np.float32, ndim=1)
    plan = _plan("copy", b, b, 0.0, backend, device)
    plan.run()
    return plan.fetch()


def default_size(device: str) -> int:
    """Elements per array: on a CPU the three arrays together span at least 4x the last-level
    cache (and 2**24 elements at least); on a GPU 2**27 (512 MiB an array, 10x an H100's L2)."""
    if backends.parse_device(device)[0] == "cuda":
        return 2**27
    llc = system.last_level_cache_bytes() or 64 * 2**20
    return max(2**24, -(-4 * llc // (3 * 4)))


def cases(
    op: str,
    backends_: list[str],
    device: str,
    n: int | None = None,
    *,
    anchor: str | None = "numpy",
    seed: int = 0,
) -> list[Case]:
    """Benchmark cases for ``op`` on each backend in ``backends_`` on ``device``.

    The numpy reference on the CPU is the anchor (``speedup_vs_numpy``) unless ``anchor`` is
    None; it is added when absent from ``backends_``. Inputs are random in [1, 2).
    """
    if op not in OPS:
        raise ValueError(f"op must be one of {', '.join(OPS)}, got {op!r}")
    n = check_count("n", n if n is not None else default_size(device))
    rng = np.random.default_rng(seed)
    b = rng.random(n, dtype=np.float32) + 1
    c = rng.random(n, dtype=np.float32) + 1

    def check(a: np.ndarray) -> None:
        step = 2**22  # in chunks: a float64 copy of a 640 MiB array is not needed at once
        for lo in range(0, n, step):
            sl = slice(lo, lo + step)
            want = b[sl] + DEFAULT_SCALAR * c[sl].astype(np.float64) if op == "triad" else b[sl]
            np.testing.assert_allclose(a[sl], want, rtol=RTOL, atol=0, err_msg=f"elements {lo}..")

    cost = stream_cost(op, n)
    work = [Work("bandwidth", cost.bytes_min / 1e9, "GB/s")]
    if cost.flops:
        work.append(Work("throughput", cost.flops / 1e9, "GFLOP/s"))
    if "numpy" in backends_:
        backends.get_runtime("numpy", device)  # numpy asked for on a GPU: an error, not the CPU
    targets = [(b_, device) for b_ in backends_ if b_ != "numpy"]
    if anchor == "numpy" or "numpy" in backends_:
        targets.insert(0, ("numpy", "cpu"))  # the anchor always runs on the host CPU
    out = []
    for backend, dev in targets:
        rt = backends.get_runtime(backend, dev)
        out.append(
            plan_case(
                kernel=f"stream_{op}",
                rt=rt,
                workload=f"n={n} float32 ({3 if op == 'triad' else 2} x {n * 4 / 2**20:.0f} MiB)",
                make_plan=lambda rt=rt: backend_module(__name__, rt.backend).StreamPlan(rt, op, b, c, DEFAULT_SCALAR),
                work=work,
                params={"op": op, "n": n, "scalar": DEFAULT_SCALAR, "bytes_per_run": cost.bytes_min},
                check=check,
                anchor=(backend == "numpy" and anchor == "numpy"),
            )
        )
    return out
