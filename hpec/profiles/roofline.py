"""Roofline predictions: a kernel's cost (operations by type, minimum DRAM bytes) on a machine
(float32 and int32 peaks, memory bandwidth).

``time = max(flops / F + other_ops / I, bytes / B)``: floating-point work at the FP32 peak
``F``, integer, compare and bit operations (everything that is not a flop, float compares
included) at the int32 peak ``I``, and the minimum traffic at the bandwidth ``B``. Operations on
16-bit lanes (op types ``i16_*``, which only SIMD CPU code counts: the stereo "vec" layout) run
at ``int16_lanes`` x ``I`` where a machine says so: a SIMD register holds twice as many int16
lanes as int32 ones (8 against 4 in SSE2's 128 bits). Where a
machine's int32 peak is unknown it is taken as ``F / 2`` (one integer op per FMA slot, as on
NVIDIA GPUs since Volta and in SIMD units whose integer and float lanes are alike), and the
prediction says so. This is the classic, cache-oblivious roofline: it bounds a kernel's time from
below, and the prediction error it shows is how far each implementation is from its machine's
ceilings."""

from __future__ import annotations

from dataclasses import dataclass

from hpec.kernels._cost import Cost


@dataclass(frozen=True)
class Machine:
    name: str
    fp32_gflops: float | None
    int32_gops: float | None
    bandwidth_gbs: float | None
    power_w: float | None = None
    basis: str = "datasheet"  # "empirical" (measured ceilings), "datasheet", or a mix described here
    int_assumed: bool = False
    int16_lanes: float = 1.0  # int16 operations a int32 operation's time (2: SIMD lanes of half the width)

    @property
    def int_rate(self) -> float | None:
        if self.int32_gops is not None:
            return self.int32_gops
        return None if self.fp32_gflops is None else self.fp32_gflops / 2


@dataclass(frozen=True)
class Prediction:
    seconds: float | None
    bound: str  # "compute", "memory" or why there is no prediction
    compute_s: float | None = None
    memory_s: float | None = None
    int_assumed: bool = False


def predict(cost: Cost, m: Machine) -> Prediction:
    other = sum(v / (m.int16_lanes if k.startswith("i16_") else 1.0) for k, v in cost.ops.items()
                if k not in ("fma", "fadd", "fmul", "fdiv", "fsqrt"))
    need_f, need_i = cost.flops > 0, other > 0
    if (need_f and m.fp32_gflops is None) or (need_i and m.int_rate is None) or m.bandwidth_gbs is None:
        missing = [n for n, miss in (("FP32 peak", need_f and m.fp32_gflops is None),
                                     ("integer peak", need_i and m.int_rate is None),
                                     ("bandwidth", m.bandwidth_gbs is None)) if miss]
        return Prediction(None, "unknown " + " and ".join(missing))
    comp = (cost.flops / (m.fp32_gflops * 1e9) if need_f else 0.0) + (other / (m.int_rate * 1e9) if need_i else 0.0)
    mem = cost.bytes_min / (m.bandwidth_gbs * 1e9)
    return Prediction(max(comp, mem), "compute" if comp >= mem else "memory", comp, mem,
                      need_i and m.int32_gops is None)
