"""Cost model of SAD block matching as implemented here (running sums down the columns, then
along the rows; int32 volumes)."""

from __future__ import annotations

from hpec.kernels._cost import Cost
from hpec.kernels.bm.params import BMParams


def bm_cost(h: int, w: int, num_d: int, params: BMParams) -> dict[str, Cost]:
    px, cells, win = h * w, h * w * num_d, params.block_size**2
    stages = {
        "prefilter": Cost(ops={"int_add": 2 * 8 * px, "int_min": 2 * 2 * px}, bytes_min=2 * (1 + 4) * px),
        # per cell: two |difference| terms (one entering, one leaving the column window), two adds
        "column_sums": Cost(ops={"int_add": 4 * cells, "int_abs": 2 * cells}, bytes_min=2 * 4 * px + 4 * cells),
        "row_sums": Cost(ops={"int_add": 2 * cells}, bytes_min=8 * cells),
        "texture": Cost(ops={"int_add": 2 * win * px}, bytes_min=8 * px),
        "select": Cost(ops={"int_cmp": 2 * cells, "int_add": 8 * px, "int_div": px}, bytes_min=4 * cells + 6 * px),
    }
    if params.lr_max_diff >= 0:
        stages["lr_check"] = Cost(ops={"int_cmp": cells + 2 * px, "int_add": cells + 2 * px}, bytes_min=4 * cells + 10 * px)
    return stages
