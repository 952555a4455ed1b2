"""SAD block matching (x-Sobel prefilter, running-sum windows, texture and uniqueness checks,
1/16 px subpixel, optional left-right check) on numpy, Taichi and Warp, bit-exact across backends.

:func:`make_plan` gives a plan with ``upload``, ``run``, ``fetch`` and ``fetch_stage`` as the
SGM plans have.
"""

from __future__ import annotations

from hpec import backends
from hpec.kernels._bench import backend_module
from hpec.kernels.bm.cost import bm_cost
from hpec.kernels.bm.params import BMParams

__all__ = ["BMParams", "bm_cost", "make_plan", "STAGES"]

STAGES = ("prefilter_left", "prefilter_right", "sad", "texture", "selected", "disparity16")


def make_plan(shape: tuple[int, int], min_d: int, num_d: int, params: BMParams, *, backend: str = "numpy", device: str = "cpu"):
    rt = backends.get_runtime(backend, device)
    return backend_module(__name__, rt.backend).BMPlan(rt, shape, min_d, num_d, params)
