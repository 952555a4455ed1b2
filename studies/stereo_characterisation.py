# ---
# jupytext:
#   text_representation: {extension: .py, format_name: percent}
# ---
# %% [markdown]
# # Stereo characterisation (the thesis' section 4.3): operations, memory, time against image size and disparity range
#
# Operations and minimum DRAM bytes per frame from the cost models (`hpec/kernels/sgm/cost.py`,
# `hpec/kernels/bm/cost.py`), the memory the Taichi plans allocate (`hpec.profiles.memory`),
# checked against the growth of the process's resident set when the plan is made (Taichi on the CPU
# keeps its buffers in host memory; memory freed earlier may be reused, so growth can be lower),
# and the time of the Taichi CPU backend (all hardware threads) on random-texture pairs, median
# of a few runs. The occupancy grid's memory against extent: a dense box of float32 log-odds and
# an int32 stamp per voxel (the thesis' 1000^3 grid at 1 byte a voxel needs 1 GB).
# Run: `python studies/stereo_characterisation.py [OUT.json] [--quick]`.

# %%
import json
import sys
import time

import numpy as np

from hpec.kernels.bm.cost import bm_cost
from hpec.kernels.sgm.cost import sgm_cost, total
from hpec.profiles.memory import plan_bytes
from hpec.stereo import BMParams, SGMParams, make_plan

QUICK = "--quick" in sys.argv


def rss() -> int:
    """Resident set size of this process, bytes (Linux /proc)."""
    import os

    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

sizes = [(120, 160), (240, 320)] if QUICK else [(240, 320), (480, 640), (960, 1280)]
disps = [32, 64] if QUICK else [64, 128, 256]
timed = {(240, 320)} if not QUICK else {(120, 160)}
rows = []
for h, w in sizes:
    for d in disps:
        for method, params in (("sgm8", SGMParams(paths=8)), ("bm", BMParams(block_size=9))):
            c = total(sgm_cost(h, w, d, params)) if method == "sgm8" else total(bm_cost(h, w, d, params))
            rss0 = rss()
            plan = make_plan("sgm" if method == "sgm8" else "bm", (h, w), 0, d, params, backend="taichi")
            mem = plan_bytes(plan)["device"]
            rss_delta = rss() - rss0  # Taichi on the CPU keeps its ndarrays in host memory
            ms = None
            if (h, w) in timed:
                rng = np.random.default_rng(0)
                left = rng.integers(0, 256, (h, w)).astype(np.uint8)
                plan.upload(left, np.roll(left, -d // 4, axis=1))
                plan.run()
                ts = []
                for _ in range(3):
                    t0 = time.perf_counter()
                    plan.run()
                    plan.fetch()
                    ts.append(time.perf_counter() - t0)
                ms = 1e3 * float(np.median(ts))
            rows.append({"method": method, "height": h, "width": w, "disparities": d, "gops": (c.flops + c.int_ops) / 1e9,
                         "ops_per_pixel": (c.flops + c.int_ops) / (h * w), "bytes_min_mb": c.bytes_min / 1e6,
                         "plan_memory_mb": mem / 1e6, "rss_delta_mb": rss_delta / 1e6, "taichi_cpu_ms": ms})
            del plan
fmt = lambda v: "" if v is None else f"{v:.1f}"  # noqa: E731
print("| method | size | D | G ops | ops/pixel | min traffic MB | plan memory MB | RSS growth MB | Taichi CPU ms |")
print("|---|---|---|---|---|---|---|---|---|")
for r in rows:
    print(f"| {r['method']} | {r['width']}x{r['height']} | {r['disparities']} | {r['gops']:.3g} | {r['ops_per_pixel']:.0f} | "
          f"{r['bytes_min_mb']:.4g} | {r['plan_memory_mb']:.4g} | {r['rss_delta_mb']:.4g} | {fmt(r['taichi_cpu_ms'])} |")

# %% [markdown]
# ## Occupancy grid memory against extent (dense box, 8 B a voxel: float32 log-odds + int32 stamp)

# %%
grid = []
for n in ((100, 200) if QUICK else (100, 250, 500, 1000)):
    grid.append({"voxels_per_side": n, "voxels": n**3, "dense_bytes": 8 * n**3, "thesis_bytes_1B": n**3})
    print(f"{n}^3 voxels: {8 * n**3 / 1e9:.3g} GB here (thesis at 1 B a voxel: {n**3 / 1e9:.3g} GB)")

args = [a for a in sys.argv[1:] if a != "--quick"]
if args:
    json.dump({"stereo": rows, "ogrid_memory": grid}, open(args[0], "w"), indent=1)
