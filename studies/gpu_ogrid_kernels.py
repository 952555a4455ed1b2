"""Occupancy insertion on a CUDA device (Warp): each kernel's GPU time per frame, for the cost
model's check (issue 6: the roofline predicts the synthetic frame's insertion 30x below what the
H100 measures, and the study needs to know which kernel holds the time).

ANCHORS.md's synthetic frame (307,200 points, 5 cm, 5.6 m range) into the dense box, points on
the device and no report read (``hpec bench ogrid``'s ``hpec_dense_resident`` case), the map
persisting between frames as in a mapping run. CUDA activity timing (``wp.timing_begin``) over
``runs`` frames after a warm-up; also the wall time of the same frames synchronised once at the
end, so launch gaps show beside the kernels' sum.

Usage (project root):  python3 studies/gpu_ogrid_kernels.py OUT.json [RUNS]
A dry run on a CPU (no kernel times there): HPEC_GPU_DEVICE=cpu python3 studies/gpu_ogrid_kernels.py /tmp/x.json 2
"""

import json
import os
import sys
import time

import numpy as np

from hpec import backends
from hpec.kernels._checks import finite_rows
from hpec.kernels.raycast.cost import ray_steps
from hpec.ogrid import OccupancyGrid
from hpec.ogrid.bench import scan_bounds
from hpec.ogrid.scenes import synthetic_room


def main(path, runs=50):
    import warp as wp

    device = os.environ.get("HPEC_GPU_DEVICE", "cuda")
    rt = backends.get_runtime("warp", device)
    pts, o = synthetic_room()
    res, rng = 0.05, 5.6
    g = OccupancyGrid(res, bounds=scan_bounds(pts, o, res, rng), backend="warp", device=device)
    dev_pts = g._box.upload(finite_rows(pts)[0])

    def frame():
        g._box.insert(dev_pts, o, res, rng, g.sensor, report=False)

    for _ in range(3):
        frame()
    rt.synchronize()
    t = time.perf_counter()
    for _ in range(runs):
        frame()
    rt.synchronize()
    wall_ms = (time.perf_counter() - t) * 1e3 / runs
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_MEMSET | wp.TIMING_MEMCPY)
    for _ in range(runs):
        frame()
    got = wp.timing_end()
    per = {}
    for r in got:
        per[r.name] = per.get(r.name, 0.0) + r.elapsed / runs
    per = dict(sorted(per.items(), key=lambda kv: -kv[1]))
    d = np.linalg.norm(pts - o, axis=1, keepdims=True)
    steps = ray_steps(o + (pts - o) * np.minimum(1.0, rng / d), o, res)
    out = {"device": rt.device_name, "runs": runs, "wall_ms_per_frame": wall_ms, "gpu_ms_per_frame": per,
           "gpu_ms_sum": sum(per.values()), "points": int(pts.shape[0]), "dda_steps": steps,
           "box_voxels": int(np.prod(g._box.shape))}
    print(f"{rt.device_name}: wall {wall_ms:.3f} ms a frame, kernels {out['gpu_ms_sum']:.3f} ms; {steps} DDA steps")
    for name, ms in per.items():
        print(f"  {ms:8.4f} ms  {name}")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1], *(int(a) for a in sys.argv[2:3]))
