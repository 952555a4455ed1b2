# ---
# jupytext:
#   text_representation: {extension: .py, format_name: percent}
# ---
# %% [markdown]
# # Cache behaviour of the CPU kernels under the Goggles' and today's cache geometries
#
# valgrind's cachegrind (`--cache-sim=yes`) runs each kernel for N and 2N frames with the first
# level (`--D1`) and last level (`--LL`) set from a processor's caches; per-frame figures are
# marginal, (run(2N) - run(N)) / N, so interpreter start-up, imports and JIT cancel. Kernels:
# the fiducial frame on a running track (numpy + OpenCV, one thread) and the numpy SGM
# reference (8 paths) at 160x120 with 32 disparities (the full 640x480 x 128 frame costs
# ~30x more; cachegrind runs ~50x slower than native).
#
# cachegrind's limits, beside every table: it simulates two levels only (first level and last
# level; no middle level, so a three-level CPU is modelled by its L1 and L2 here), LRU
# replacement, no hardware prefetch, write-allocate; instruction counts are those of this
# x86-64 build, not of the modelled processor's ISA.
#
# Also the Taichi SGM kernel (compiled; Taichi's threads serialised under valgrind), whose
# counted instructions per frame are set against the cost model's operations, and the compiled
# fiducial frame (marker windows and the pose and MEKF kernels, Warp CPU) with each of its stages
# alone, against `fiducial_nav/cost.py` (needs valgrind >= 3.24: `HPEC_VALGRIND=/path/valgrind`).
# Run: `python studies/cache_profile.py [OUT.json] [--quick] [--kernels=a,b]` (quick: the
# fiducial kernel only, one geometry).

# %%
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# (size, associativity, line) per level; sources beside each
GEOMETRIES = {
    "via_c7": {"D1": (65536, 4, 64), "LL": (131072, 32, 64),
               "source": "VIA C7 datasheet: 64 KB 4-way L1 data, 128 KB 32-way exclusive L2"},
    "atom_n270": {"D1": (24576, 6, 64), "LL": (524288, 8, 64),
                  "source": "Intel Atom N270 (Bonnell): 24 KB 6-way L1 data, 512 KB 8-way L2"},
    "this_vm": {"D1": (49152, 12, 64), "LL": (2097152, 16, 64),
                "source": "this VM's lscpu: 48 KB L1d, 2 MB L2 per core (12- and 16-way as Intel's Xeon cores)"},
}
KERNELS = {"fiducial_frame": 20, "fiducial_frame_warp": 40, "sgm8_numpy_160x120_d32": 2, "sgm8_taichi_160x120_d32": 4,
           "bm_taichi_640x480_d128": 2, "ogrid_taichi_synthetic": 2}
# the compiled fiducial frame's stages alone, for the cost model's check (this VM's geometry only:
# instruction counts do not depend on the simulated caches): kernel -> (frames, model stages)
FIDUCIAL_STAGES = {"fiducial_threshold": (40, ("threshold",)),
                   "fiducial_markers_kernel": (40, ("label", "candidates", "moments")),
                   "fiducial_pose_kernel": (200, ("bias", "undistort", "haralick", "gauss_newton")),
                   "fiducial_mekf_kernel": (200, ("mekf",))}
KERNELS.update({k: n for k, (n, _) in FIDUCIAL_STAGES.items()})
# Warp's CPU flags for the compiled fiducial kernels under valgrind (the worker's comment says why)
WARP_FLAGS = "-mllvm=-inline-threshold=9000 -mllvm=-inline-cold-callsite-threshold=3000 -mllvm=-slp-recursion-max-depth=4"
WARP_CACHE = Path(tempfile.gettempdir()) / "hpec_cachegrind_warp"
# valgrind to run: $HPEC_VALGRIND, else the one on PATH. Debian 12's 3.19 cannot decode an AVX
# instruction (VEX vmovq) in the compiled pose kernel; 3.24, built from Debian's source, can
VALGRIND = os.environ.get("HPEC_VALGRIND", "valgrind")

WORKER = r'''
import sys, numpy as np
kernel, n = sys.argv[1], int(sys.argv[2])
WARP_FLAGS = sys.argv[3] if len(sys.argv) > 3 else None
if kernel == "fiducial_frame":
    import cv2
    cv2.setNumThreads(1)
    from fiducial_nav.bench import fiducial_frame
    from fiducial_nav.track import Tracker
    img, cam, tgt, R, t = fiducial_frame(np.random.default_rng(0))
    tr = Tracker(cam, tgt)
    tr.step(img, 0.0)
    for i in range(n):
        tr.step(img, 0.1 * (i + 1))
elif kernel.startswith("fiducial_"):  # the compiled path (Warp CPU kernels, one thread)
    from hpec.backends import import_warp
    # Warp's default flags less -march=native: its cache key then leaves out the host's ISA
    # features, which valgrind's CPU reports otherwise (the kernels would be rebuilt under valgrind,
    # hours), so the objects a first run builds outside valgrind are loaded (see run()); the
    # code is still built for the host (measured: AVX instructions in the objects either way)
    import_warp().config.cpu_compiler_flags = WARP_FLAGS
    import cv2
    cv2.setNumThreads(1)
    from fiducial_nav.bench import fiducial_frame
    from fiducial_nav.detect import MarkerTracker, dark_mask, detect
    from fiducial_nav.mekf import MEKF
    from fiducial_nav.pose import TrackingPose, estimate_pose
    from fiducial_nav.track import Tracker
    img, cam, tgt, R, t = fiducial_frame(np.random.default_rng(0))
    d0 = detect(img, tgt)
    p0 = estimate_pose(d0.centres, cam, tgt)
    if kernel == "fiducial_frame_warp":
        tr = Tracker(cam, tgt, marker_search="warp", pose_backend="warp", filter_backend="warp")
        tr.step(img, 0.0)
        tr.step(img, 0.1)  # kernels compiled (or loaded) outside the counted difference
        for i in range(n):
            r = tr.step(img, 0.1 * (i + 2))
            assert r.search == "markers", r.search
    elif kernel == "fiducial_threshold":
        mt = MarkerTracker(tgt)
        u0, v0, u1, v1 = mt.threshold_box(img.shape, mt.windows(img.shape, d0.centres, d0.radii))
        box = img[v0:v1, u0:u1]
        for _ in range(n):
            dark_mask(box, mt.params)
    else:  # one kernel relaunched on the same inputs: the kernel's own instructions and its launch
        if kernel == "fiducial_markers_kernel":
            mt = MarkerTracker(tgt, backend="warp")
            assert mt.detect(img, d0).ok
            cmd = mt._plan.cmd
        elif kernel == "fiducial_pose_kernel":
            tp = TrackingPose(cam, tgt, backend="warp")
            tp.solve(d0.centres, (p0.R, p0.t))
            cmd = tp._plan.cmd
        else:
            f = MEKF(backend="warp")
            f.update(p0.R, p0.t)
            f.step(0.1, (p0.R, p0.t))
            cmd = f._plan.cmds[True]
        for _ in range(n):
            cmd.launch()
elif kernel == "bm_taichi_640x480_d128":  # the study's BM workload: the EuRoC pair, block 9, D = 128
    from hpec.stereo import BMParams, make_plan
    from hpec.stereo.data import euroc_640x480
    left, right = euroc_640x480()
    p = make_plan("bm", left.shape, 0, 128, BMParams(block_size=9), backend="taichi")
    p.upload(left, right)
    p.run()
    for _ in range(n):
        p.run()
    p.fetch()
elif kernel == "ogrid_taichi_synthetic":  # the study's insertion: ANCHORS.md's frame into its box
    from hpec.ogrid import OccupancyGrid
    from hpec.ogrid.bench import scan_bounds
    from hpec.ogrid.scenes import synthetic_room
    pts, o = synthetic_room()
    g = OccupancyGrid(0.05, bounds=scan_bounds(pts, o, 0.05, 5.6), backend="taichi")
    g.insert_point_cloud(pts, o, max_range=5.6)  # compiled outside the counted difference
    for _ in range(n):
        g.insert_point_cloud(pts, o, max_range=5.6)
else:
    from hpec.stereo import SGMParams, make_plan
    rng = np.random.default_rng(0)
    left = rng.integers(0, 256, (120, 160)).astype(np.uint8)
    right = np.roll(left, -5, axis=1)
    backend = "taichi" if "taichi" in kernel else "numpy"
    p = make_plan("sgm", left.shape, 0, 32, SGMParams(paths=8), backend=backend)
    p.upload(left, right)
    p.run()  # compile outside the counted difference (it cancels anyway)
    for _ in range(n):
        p.run()
    p.fetch()
'''


def run(kernel, n, geo):
    g = GEOMETRIES[geo]
    with tempfile.TemporaryDirectory() as d:
        w = Path(d) / "worker.py"
        w.write_text(WORKER)
        out = Path(d) / "cg.out"
        args = [sys.executable, str(w), kernel, str(n)]
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        if kernel.startswith("fiducial_") and kernel != "fiducial_frame":
            args.append(WARP_FLAGS)
            env["HPEC_WARP_CACHE_DIR"] = str(WARP_CACHE)
            warm = subprocess.run(args[:3] + ["1"] + args[4:], cwd=ROOT, capture_output=True, text=True, env=env)
            if warm.returncode != 0:  # builds the kernels natively, so valgrind loads them from the cache
                raise RuntimeError(f"{kernel} failed outside valgrind: {warm.stderr[-800:]}")
        cmd = [VALGRIND, "--tool=cachegrind", "--cache-sim=yes", f"--cachegrind-out-file={out}",
               "--D1=%d,%d,%d" % g["D1"], "--LL=%d,%d,%d" % g["LL"], "--I1=32768,8,64", *args]
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)
        if r.returncode != 0:
            raise RuntimeError(f"cachegrind failed for {kernel} x{n} on {geo}: {r.stderr[-800:]}")
        text = out.read_text()
    events = re.search(r"^events: (.*)$", text, re.M).group(1).split()
    summary = [int(v) for v in re.search(r"^summary: (.*)$", text, re.M).group(1).split()]
    return dict(zip(events, summary))


def marginal(kernel, geo):
    n = KERNELS[kernel]
    a, b = run(kernel, n, geo), run(kernel, 2 * n, geo)
    per = {k: (b[k] - a[k]) / n for k in a}
    d_acc = per["Dr"] + per["Dw"]
    d1 = per["D1mr"] + per["D1mw"]
    ll = per["DLmr"] + per["DLmw"]
    from hpec import system

    return {"kernel": kernel, "geometry": geo, "frames": n, "commit": system.commit(), "host": system.cpu_model(),
            "cache_D1": "%d B %d-way %d B lines" % GEOMETRIES[geo]["D1"],
            "cache_LL": "%d B %d-way %d B lines" % GEOMETRIES[geo]["LL"], "instructions_per_frame": per["Ir"],
            "data_accesses_per_frame": d_acc, "d1_misses_per_frame": d1, "ll_misses_per_frame": ll,
            "d1_miss_rate_pct": 100 * d1 / d_acc, "ll_miss_rate_pct": 100 * ll / d_acc,
            "ll_miss_bytes_per_frame": 64 * ll, "source": GEOMETRIES[geo]["source"], **model_check(kernel, per["Ir"])}


def model_check(kernel, instructions):
    """Counted instructions per frame against the cost model's operations (the SGM kernels, the
    compiled fiducial frame and its stages)."""
    if kernel == "fiducial_frame_warp" or kernel in FIDUCIAL_STAGES:
        from fiducial_nav.cost import bench_frame_work, frame_cost

        stages = frame_cost(bench_frame_work("markers"))
        names = FIDUCIAL_STAGES[kernel][1] if kernel in FIDUCIAL_STAGES else tuple(stages)
        ops = sum(stages[k].operations for k in names)
        return {"model_ops_per_frame": ops, "instructions_over_model_ops": instructions / ops}
    if kernel in ("bm_taichi_640x480_d128", "ogrid_taichi_synthetic"):  # the study's own workloads
        from hpec.profiles.study import bm_workload_cost, workload_costs

        ops = (bm_workload_cost("vec") if kernel.startswith("bm") else workload_costs()["ogrid_insert"]).operations
        return {"model_ops_per_frame": ops, "instructions_over_model_ops": instructions / ops}
    if not kernel.startswith("sgm8"):
        return {"model_ops_per_frame": None, "instructions_over_model_ops": None}
    from hpec.kernels.sgm.cost import sgm_cost, total
    from hpec.stereo import SGMParams

    c = total(sgm_cost(120, 160, 32, SGMParams(paths=8)))
    ops = c.operations
    return {"model_ops_per_frame": ops, "instructions_over_model_ops": instructions / ops}


# %%
if __name__ == "__main__":
    quick = "--quick" in sys.argv
    only = [a.split("=", 1)[1].split(",") for a in sys.argv[1:] if a.startswith("--kernels=")]
    args = [a for a in sys.argv[1:] if a != "--quick" and not a.startswith("--kernels=")]
    kernels = ["fiducial_frame"] if quick else (only[0] if only else list(KERNELS))
    geos = ["via_c7"] if quick else list(GEOMETRIES)
    if quick:
        KERNELS["fiducial_frame"] = 3
    rows = []
    for k in kernels:
        for g in ["this_vm"] if k in FIDUCIAL_STAGES and "this_vm" in geos else geos:
            r = marginal(k, g)
            rows.append(r)
            ratio = r["instructions_over_model_ops"]
            print(f"{k:24s} {g:10s} Ir/frame {r['instructions_per_frame']:.4g}  D1 miss {r['d1_miss_rate_pct']:.2f} %"
                  f"  LL miss {r['ll_miss_rate_pct']:.3f} %  ({r['ll_miss_bytes_per_frame'] / 1e6:.3g} MB/frame)"
                  + (f"  {ratio:.3g} instructions / model op" if ratio else ""), flush=True)
    if args:  # rows of other kernels already in the file are kept
        old = json.loads(Path(args[0]).read_text()) if Path(args[0]).is_file() else []
        keep = [r for r in old if r["kernel"] not in kernels]
        json.dump(keep + rows, open(args[0], "w"), indent=1)
