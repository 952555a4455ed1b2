"""Cost model of the SGM stages: integer operations by type and the fewest DRAM bytes each
stage moves as this project implements it (census codes uint64, costs uint8, summed costs
int32, one pass over the cost volume per path; each path's costs kept apart and summed once
in the "lanes" layout)."""

from __future__ import annotations

from hpec.kernels._cost import Cost, total  # noqa: F401 (total: the stages summed, for callers)
from hpec.kernels.sgm.params import PATHS, SGMParams


def sgm_cost(h: int, w: int, num_d: int, params: SGMParams, aggregation: str = "line") -> dict[str, Cost]:
    """Per stage, for one frame of h x w pixels and num_d disparities (both images' census).

    ``aggregation``: "line" (and "tile", and "vec": Taichi's CPU line walk on 16-disparity
    vectors, the same operations on int16 lanes (``i16_`` ops, S int16 where every sum fits,
    which a SIMD CPU runs at twice the int32 rate: ``hpec.profiles.roofline``): each path adds into S in
    turn; "lanes" (Warp on CUDA;
    "shfl" and "words", the CUDA default, are the same layout with warp shuffles, "words" with consecutive
    disparities a lane, so the same operations and bytes): each path writes its own L (uint8
    when census bits + P2 <= 255, else uint16) and the select stage sums them without storing S,
    the right view's winner by atomic minima.
    """
    px, cells = h * w, h * w * num_d
    bits, paths = params.census_bits, len(PATHS[params.paths])
    stages = {
        # per pixel and comparison: compare, shift, or; reads 1 B (uint8 image) and writes 8 B
        "census": Cost(ops={"int_cmp": 2 * px * bits, "int_shift": 2 * px * bits, "int_or": 2 * px * bits},
                       bytes_min=2 * px * (1 + 8)),
        # per cell: xor, popcount, bounds compare; census read once per pixel, cost written
        "cost": Cost(ops={"int_xor": cells, "popcount": cells, "int_cmp": cells}, bytes_min=2 * px * 8 + cells),
    }
    if aggregation in ("line", "tile", "vec"):
        sb = 2 if aggregation == "vec" and params.summed_cost_max < 2**15 - 1 else 4  # bytes of a summed cost
        # per path and cell: 2 adds of P1, 3 mins for the candidate, add C, subtract the
        # previous minimum, 1 min for the next minimum, add into S; C read, S read and written.
        # "vec" walks int16 lanes (the path's costs, and S where sb is 2): i16_ ops (roofline.py)
        w = "i16_" if aggregation == "vec" else "int_"
        ops = {f"{w}add": 4 * paths * cells, f"{w}min": 4 * paths * cells}
        s_add = "i16_add" if sb == 2 else "int_add"
        ops[s_add] = ops.get(s_add, 0) + paths * cells
        stages["aggregate"] = Cost(ops=ops, bytes_min=paths * (cells + 2 * sb * cells))
        # two passes over the cell's summed costs (winner, second best), subpixel per pixel
        stages["select"] = Cost(ops={"int_cmp": 2 * cells, "int_add": 8 * px, "int_div": px},
                                bytes_min=sb * cells + 2 * px + 4 * px)
        if params.lr_check:
            stages["lr_check"] = Cost(ops={"int_cmp": cells + 2 * px, "int_add": cells + 2 * px},
                                      bytes_min=sb * cells + 10 * px)
    elif aggregation in ("lanes", "shfl", "words"):
        lb = 1 if params.path_cost_max <= 255 else 2
        # C read and L written per path
        stages["aggregate"] = Cost(ops={"int_add": 4 * paths * cells, "int_min": 4 * paths * cells},
                                   bytes_min=paths * (cells + lb * cells))
        # S summed from every path's L (read once) and never stored; packing S * 1024 + k, two
        # block minima; the right view's winner by an atomic minimum per cell
        stages["select"] = Cost(ops={"int_add": paths * cells + 8 * px, "int_cmp": 2 * cells, "int_shift": cells,
                                     "int_div": px}, bytes_min=paths * lb * cells + 2 * px + 4 * px)
        if params.lr_check:
            stages["lr_check"] = Cost(ops={"atomic_min": cells, "int_cmp": 2 * px, "int_add": 2 * px}, bytes_min=18 * px)
    else:
        raise ValueError(f"aggregation must be 'line', 'tile', 'vec', 'lanes', 'shfl' or 'words', got {aggregation!r}")
    if params.median:
        stages["median"] = Cost(ops={"int_cmp": 162 * px}, bytes_min=4 * px)
    return stages

