"""The record every kernel's cost model returns."""

from __future__ import annotations

from dataclasses import dataclass, field


# Floating-point operations, an FMA counting two; float compares ("fcmp") are neither flops
# nor integer operations.
FLOP_WEIGHTS = {"fma": 2, "fadd": 1, "fmul": 1, "fdiv": 1, "fsqrt": 1}


@dataclass(frozen=True)
class Cost:
    """Operations by type and the fewest DRAM bytes one call must move.

    ``ops`` counts operations by type, e.g. ``{"fma": n, "fadd": m}``; an FMA is two
    floating-point operations in :attr:`flops`, as the roofline literature counts it (division
    and square root one each).
    ``bytes_min`` counts each input read once and each output written once.
    """

    ops: dict[str, int] = field(default_factory=dict)
    bytes_min: int = 0

    @property
    def flops(self) -> int:
        return sum(FLOP_WEIGHTS[k] * v for k, v in self.ops.items() if k in FLOP_WEIGHTS)

    @property
    def int_ops(self) -> int:
        """Integer (and bit) operations: every op type not counted in :attr:`flops`."""
        return sum(v for k, v in self.ops.items() if k not in FLOP_WEIGHTS and k != "fcmp")

    @property
    def operations(self) -> int:
        """Every operation counted: :attr:`flops` (an FMA two), :attr:`int_ops` and float compares."""
        return self.flops + self.int_ops + self.ops.get("fcmp", 0)

    @property
    def arithmetic_intensity(self) -> float:
        """Floating-point operations per DRAM byte."""
        return self.flops / self.bytes_min if self.bytes_min else float("inf")


def total(stages: dict[str, Cost]) -> Cost:
    """One Cost of a kernel's stages: their operations by type and their bytes summed."""
    ops: dict[str, int] = {}
    for c in stages.values():
        for k, v in c.ops.items():
            ops[k] = ops.get(k, 0) + v
    return Cost(ops=ops, bytes_min=sum(c.bytes_min for c in stages.values()))
