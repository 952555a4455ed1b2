"""Cost model of SAD block matching as implemented here (running sums down the columns, then
along the rows): the "scalar" layout through two int32 volumes, the "vec" layout (Taichi's CPU
default) in bands whose column sums and row scratch stay in cache, so that only the images, the
texture and the outputs reach DRAM; the same operations."""

from __future__ import annotations

from hpec.kernels._cost import Cost
from hpec.kernels.bm.params import BMParams


def bm_cost(h: int, w: int, num_d: int, params: BMParams, layout: str = "scalar") -> dict[str, Cost]:
    if layout not in ("scalar", "vec"):
        raise ValueError(f"layout must be 'scalar' or 'vec', got {layout!r}")
    px, cells, win = h * w, h * w * num_d, params.block_size**2
    vol = layout == "scalar"  # the column sums and the window sums go through DRAM volumes
    stages = {
        "prefilter": Cost(ops={"int_add": 2 * 8 * px, "int_min": 2 * 2 * px}, bytes_min=2 * (1 + 4) * px),
        # per cell: two |difference| terms (one entering, one leaving the column window), two adds;
        # vec: both images' prefiltered rows read twice (entering and leaving)
        "column_sums": Cost(ops={"int_add": 4 * cells, "int_abs": 2 * cells},
                            bytes_min=2 * 4 * px + 4 * cells if vol else 2 * 2 * 4 * px),
        "row_sums": Cost(ops={"int_add": 2 * cells}, bytes_min=8 * cells if vol else 0),
        "texture": Cost(ops={"int_add": 2 * win * px}, bytes_min=8 * px),
        "select": Cost(ops={"int_cmp": 2 * cells, "int_add": 8 * px, "int_div": px},
                       bytes_min=(4 * cells if vol else 4 * px) + 6 * px),
    }
    if params.lr_max_diff >= 0:
        stages["lr_check"] = Cost(ops={"int_cmp": cells + 2 * px, "int_add": cells + 2 * px}, bytes_min=4 * cells + 10 * px)
    return stages
