"""Cost model of the STREAM kernels (McCalpin): operations and the bytes STREAM counts."""

from __future__ import annotations

from hpec.kernels._cost import Cost

OPS = ("copy", "triad")


def stream_cost(op: str, n: int) -> Cost:
    """``copy``: a = b, 8 B per element. ``triad``: a = b + s*c, one FMA and 12 B per element.

    Bytes are those STREAM counts (each array read or written once); write-allocate traffic
    on CPUs (the line of ``a`` read before it is written) is not counted, as in STREAM.
    """
    if op == "copy":
        return Cost(ops={}, bytes_min=8 * n)
    if op == "triad":
        return Cost(ops={"fma": n}, bytes_min=12 * n)
    raise ValueError(f"op must be one of {', '.join(OPS)}, got {op!r}")
