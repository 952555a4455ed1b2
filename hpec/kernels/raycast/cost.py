"""Cost model of OctoMap-exact scan insertion as the Taichi / Warp kernels do it.

Per point (``_mark``'s set-up, float32 operations done in double): the offset to the origin
(3 fadd), its squared norm (3 fmul, 2 fadd) and square root, the cut at max_range when beyond
it (3 fdiv, 3 fmul, 3 fadd: counted for every point, an upper bound), the point's and the end's
keys (6 fmul and 6 floor, counted as fadd), the direction (3 fdiv after a second norm: 3 fadd,
3 fmul, 2 fadd, 1 fsqrt) and per axis tMax and tDelta (2 fdiv); about 30 float compares and 20
integer operations of tests and index arithmetic.

Per DDA step: 3 double compares pick the axis, one double add advances its tMax, one integer
add the linear index; one integer compare with the end's index and one min of 3 and compare
with the length; one 1 B stamp load, and on the voxel's first touch in the scan a 1 B stamp and
a 1 B block-flag store (no atomics: every writer writes the same value). Per point also its end
voxel's int32 index, written by ``_mark`` and read by ``_mark_occ``, which stores the occupied
stamp.

``_apply``: one flag load and compare per block of 256 voxels of the box; per voxel of a
flagged block (``swept``) a stamp load and compare; per voxel touched a 4 B log-odds read and
write, one float add, two compares (clamp) and a stamp cleared.

The block-sparse map (``BlockMap``) marks into a window box the same way, then looks at each of
the window's 8^3 blocks (``window_blocks``): 64 rows, two block-flag loads and compares each;
for each touched block (``touched_blocks``) its 512 voxels' stamps are read and compared (that
is its ``swept``), and on the device its two index entries (top and page, int32) are read and
its (block, slot) pair of int32 written and read by the update (24 B); the touched flags (1 B a
window block) are counted once. A new block's allocation (an
atomic add and its 12 B key) and a new page's are left out: a scan adds few.

Bytes are the fewest a frame must move through DRAM: the points (12 B each) and their end
indices (4 B written, 4 B read), the stamps of the touched voxels written once and cleared
once, the box's block flags read once by ``_apply`` and the touched voxels' log-odds read and
written. A step's stamp load mostly hits in cache (rays near the origin share voxels) and is
left out of ``bytes_min``, as is the scan's sharing of voxels between rays.
"""

from __future__ import annotations

import numpy as np

from hpec.kernels._cost import Cost


def ray_steps(points: np.ndarray, origin: np.ndarray, res: float) -> int:
    """Voxel steps the DDA takes for a scan: the L1 distance in voxels from origin to end point."""
    d = np.abs(np.floor(np.asarray(points, np.float64) / res) - np.floor(np.asarray(origin, np.float64) / res))
    return int(d.sum())


def insertion_cost(n_rays: int, steps: int, box_cells: int = 0, touched: int = 0, swept: int | None = None,
                   window_blocks: int = 0, touched_blocks: int = 0) -> Cost:
    """Operations and minimum bytes of one scan: ``n_rays`` points, ``steps`` DDA steps in
    all (see :func:`ray_steps`), ``box_cells`` voxels in the box (or the block map's window; 0
    for the host-merged map), ``touched`` voxels updated and ``swept`` voxels in the blocks the
    update sweeps (default ``touched``, the least it can be; for the block map 512 a touched
    block); for the block map also its window's 8^3 blocks and the touched ones."""
    swept = touched if swept is None else int(swept)
    flags = -(-int(box_cells) // 256)
    blocks_cmp = 128 * int(window_blocks)  # 64 rows x 2 flag compares
    return Cost(
        ops={"fadd": n_rays * 25 + steps + touched, "fmul": n_rays * 15, "fdiv": n_rays * 12,
             "fsqrt": n_rays * 2, "fcmp": n_rays * 30 + steps * 5 + touched * 2,
             "int_add": n_rays * 12 + steps * 1, "int_cmp": n_rays * 8 + steps * 2 + flags + swept + blocks_cmp},
        bytes_min=20 * n_rays + 2 * touched + flags + 8 * touched + int(window_blocks) + 24 * int(touched_blocks),
    )
