"""Semi-Global Matching stages (census, Hamming cost, path aggregation, selection, left-right
check, median) on numpy, Taichi and Warp, integer throughout and bit-exact across backends.

:func:`make_plan` gives a plan for one image size and disparity range: ``upload(left,
right)`` (grey integer images), ``run()`` (launches only), ``fetch()`` (int16 disparity in
1/16 px, invalid = (min_d - 1) * 16) and ``fetch_stage(name)`` for the intermediate buffers.
"""

from __future__ import annotations

from hpec import backends
from hpec.kernels._bench import backend_module
from hpec.kernels.sgm.cost import sgm_cost, total
from hpec.kernels.sgm.params import DISP_SCALE, PATHS, SGMParams

__all__ = ["SGMParams", "PATHS", "DISP_SCALE", "make_plan", "sgm_cost", "total", "STAGES"]

STAGES = ("census_left", "census_right", "cost", "summed", "selected", "right", "checked", "disparity16")


def make_plan(shape: tuple[int, int], min_d: int, num_d: int, params: SGMParams, *, backend: str = "numpy", device: str = "cpu"):
    """A ready SGM plan on (backend, device) for images of ``shape`` (H, W)."""
    rt = backends.get_runtime(backend, device)
    return backend_module(__name__, rt.backend).SGMPlan(rt, shape, min_d, num_d, params)
