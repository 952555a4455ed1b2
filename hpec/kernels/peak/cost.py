"""Cost model of the compute-ceiling kernel: independent FMA chains per element."""

from __future__ import annotations

from hpec.kernels._cost import Cost

CHAINS = 8  # independent chains per element: enough to cover FMA latency x issue width


def fma_chains_cost(n: int, iterations: int, chains: int = CHAINS) -> Cost:
    """Per element: ``chains - 1`` adds to seed the chains, ``chains * iterations`` FMAs,
    ``chains - 1`` adds to sum them; one float32 read and one written (8 B)."""
    return Cost(ops={"fma": n * chains * iterations, "fadd": n * 2 * (chains - 1)}, bytes_min=8 * n)
