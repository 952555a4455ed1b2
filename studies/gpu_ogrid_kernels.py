"""Occupancy insertion on a CUDA device (Warp): each kernel's GPU time per frame, for the cost
model's check (issue 6: the roofline predicts the synthetic frame's insertion 30x below what the
H100 measures, and the study needs to know which kernel holds the time).

ANCHORS.md's synthetic frame (307,200 points, 5 cm, 5.6 m range) into the dense box, points on
the device and no report read (``hpec bench ogrid``'s ``hpec_dense_resident`` case), the map
persisting between frames as in a mapping run. CUDA activity timing (``wp.timing_begin``) over
``runs`` frames after a warm-up; also the wall time of the same frames synchronised once at the
end, so launch gaps show beside the kernels' sum.

LAYOUT ``sparse``: the same frame into the block-sparse map (no bounds) through the API with device
points (``hpec bench ogrid``'s ``hpec_sparse_device`` case: the counts and the index state read
back once at the end; pages and pool slots allocated on the device, the report made), the map
persisting between frames (on a GPU its window is origin +- max_range, no bounds read back); besides the kernels,
the host time of each of ``BlockMap.insert``'s phases (each synchronised at its end, in a
separate pass, so the kernels and the wall above are not perturbed by it).

Usage (project root):  python3 studies/gpu_ogrid_kernels.py OUT.json [RUNS] [dense|sparse]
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


def phases(g, dev_pts, o, rng, runs, sync) -> dict:
    """Mean host time (ms) of each phase of ``BlockMap.insert`` over ``runs`` frames, each phase
    ended by ``sync`` (the phases as the method runs them: the points' bounds only where the map's
    window is "points"; the allocation, the update and the one read of counts and index state
    together as "update")."""
    from hpec.kernels import raycast

    bm, res = g._blocks, g.resolution
    t = {k: 0.0 for k in ("window", "mark", "touched", "update")}
    for _ in range(runs):
        a = time.perf_counter()
        c = raycast.scan_constants(o, res, rng)
        if bm.window_for(bm.window, res, rng) == "range":
            o32, r32 = np.asarray(o, np.float32), np.float32(rng)
            mn, mx = o32 - r32, o32 + r32
        else:
            mn, mx, _ = bm._mod.points_bounds(dev_pts)
        wlo, wshape = raycast._scan_window(None, o, res, rng, extent=(mn, mx))
        e = bm.EDGE
        lo = (wlo // e) * e
        win = bm._win
        nb, blo = np.asarray(win.shape, np.int64) // e, lo // e
        pages = raycast.window_pages(blo, nb)
        sync(); b = time.perf_counter(); t["window"] += b - a
        win.mark(dev_pts, c, lo)
        sync(); a = time.perf_counter(); t["mark"] += a - b
        win.touched_blocks(nb, blo, bm._pool)
        sync(); b = time.perf_counter(); t["touched"] += b - a
        _, state = win.update_pool(nb, blo, pages, bm._pool, g.sensor.hit, g.sensor.miss, *g.sensor.clamp)
        if state[3] or state[4]:
            raise RuntimeError("the pool or the index filled up during the phase timing (warm-up too short)")
        sync(); t["update"] += time.perf_counter() - b
    return {k: 1e3 * v / runs for k, v in t.items()}


def main(path, runs=50, layout="dense"):
    import warp as wp

    device = os.environ.get("HPEC_GPU_DEVICE", "cuda")
    rt = backends.get_runtime("warp", device)
    pts, o = synthetic_room()
    res, rng = 0.05, 5.6
    if layout not in ("dense", "sparse"):
        raise SystemExit(f"layout must be dense or sparse, got {layout!r}")
    if layout == "dense":
        g = OccupancyGrid(res, bounds=scan_bounds(pts, o, res, rng), backend="warp", device=device)
        dev_pts = g._box.upload(finite_rows(pts)[0])

        def frame():
            g._box.insert(dev_pts, o, res, rng, g.sensor, report=False)
    else:
        g = OccupancyGrid(res, backend="warp", device=device)
        dev_pts = g._blocks.upload(finite_rows(pts)[0])

        def frame():
            g.insert_point_cloud(dev_pts, o, max_range=rng)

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
    store = g._store
    out = {"device": rt.device_name, "layout": layout, "runs": runs, "wall_ms_per_frame": wall_ms,
           "gpu_ms_per_frame": per, "gpu_ms_sum": sum(per.values()), "points": int(pts.shape[0]), "dda_steps": steps,
           "box_voxels": int(np.prod(store._win.shape if layout == "sparse" else store.shape))}
    if layout == "sparse":
        out["blocks"] = store.blocks
        out["host_phase_ms"] = phases(g, dev_pts, o, rng, runs, rt.synchronize)
    print(f"{rt.device_name} ({layout}): wall {wall_ms:.3f} ms a frame, kernels {out['gpu_ms_sum']:.3f} ms; "
          f"{steps} DDA steps")
    for name, ms in per.items():
        print(f"  {ms:8.4f} ms  {name}")
    for name, ms in out.get("host_phase_ms", {}).items():
        print(f"  {ms:8.4f} ms  phase {name} (synchronised)")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1], *(int(a) for a in sys.argv[2:3]), *sys.argv[3:4])
