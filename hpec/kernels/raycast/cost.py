"""Cost model of OctoMap-exact scan insertion as the Taichi / Warp kernels do it.

Per point (``_mark``'s set-up, float32 operations done in double): the offset to the origin
(3 fadd), its squared norm (3 fmul, 2 fadd) and square root, the cut at max_range when beyond
it (3 fdiv, 3 fmul, 3 fadd: counted for every point, an upper bound), the point's and the end's
keys (6 fmul and 6 floor, counted as fadd), the direction (3 fdiv after a second norm: 3 fadd,
3 fmul, 2 fadd, 1 fsqrt) and per axis tMax and tDelta (2 fdiv); about 30 float compares and 20
integer operations of tests and index arithmetic.

Per DDA step: 3 double compares pick the axis, one double add advances its tMax, one integer
add the linear index; one integer compare with the end's index and one min of 3 and compare
with the length; one 4 B stamp load, and an atomic max on the voxel's first touch in the scan.

Per voxel of the box (``_apply``): a 4 B stamp load; per voxel touched: a 4 B log-odds read
and write, one float add and two compares (clamp).

Bytes are the fewest a frame must move through DRAM: the points (12 B each), the stamps of the
touched voxels written once, the box's stamps read once by ``_apply`` and the touched voxels'
log-odds read and written. A step's stamp load mostly hits in cache (rays near the origin share
voxels) and is left out of ``bytes_min``, as is the scan's sharing of voxels between rays.
"""

from __future__ import annotations

import numpy as np

from hpec.kernels._cost import Cost


def ray_steps(points: np.ndarray, origin: np.ndarray, res: float) -> int:
    """Voxel steps the DDA takes for a scan: the L1 distance in voxels from origin to end point."""
    d = np.abs(np.floor(np.asarray(points, np.float64) / res) - np.floor(np.asarray(origin, np.float64) / res))
    return int(d.sum())


def insertion_cost(n_rays: int, steps: int, box_cells: int = 0, touched: int = 0) -> Cost:
    """Operations and minimum bytes of one scan: ``n_rays`` points, ``steps`` DDA steps in
    all (see :func:`ray_steps`), ``box_cells`` voxels in the box ``_apply`` sweeps (0 for the
    host-merged map) and ``touched`` voxels updated."""
    return Cost(
        ops={"fadd": n_rays * 25 + steps + touched, "fmul": n_rays * 15, "fdiv": n_rays * 12,
             "fsqrt": n_rays * 2, "fcmp": n_rays * 30 + steps * 5 + touched * 2,
             "int_add": n_rays * 12 + steps * 1, "int_cmp": n_rays * 8 + steps * 2 + box_cells},
        bytes_min=12 * n_rays + 4 * touched + 4 * box_cells + 8 * touched,
    )
