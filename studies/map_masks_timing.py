"""The device masks a block-sparse map gives the distance field and the planner
(``OccupancyGrid.device_masks``: "occupied" with a 10-voxel pad, "state" with 12), timed on
ANCHORS.md's synthetic frame (307,200 points, 5 cm, 5.6 m range) inserted once: the median of
30 calls (5 on a CPU) after one untimed, each synchronised (Warp) at its end.

Usage (project root):  python3 studies/map_masks_timing.py BACKEND DEVICE     e.g. warp cuda
"""

import sys
import time

import numpy as np

from hpec.ogrid import OccupancyGrid
from hpec.ogrid.scenes import synthetic_room


def main(backend: str, device: str) -> None:
    pts, org = synthetic_room()
    g = OccupancyGrid(0.05, backend=backend, device=device)
    g.insert_point_cloud(pts, org, max_range=5.6)
    sync = lambda: None  # noqa: E731 (Taichi's to_numpy and Warp's read inside the call wait already)
    if backend == "warp":
        import warp as wp

        sync = wp.synchronize
    for kind, pad in (("occupied", 10), ("state", 12)):
        g.device_masks(kind, pad)
        sync()
        ts = []
        for _ in range(30 if device.startswith("cuda") else 5):
            t = time.perf_counter()
            m = g.device_masks(kind, pad)
            sync()
            ts.append(time.perf_counter() - t)
        print(f"{backend} {device} {kind} blocks {g._blocks.blocks} shape {m[1]} median ms {1e3 * np.median(ts):.3f}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python3 studies/map_masks_timing.py BACKEND DEVICE")
    main(sys.argv[1], sys.argv[2])
