"""Where `hpec slam`'s planning time goes, on one backend and device: the EuRoC run (dense box
map, as `hpec bench slam --pipeline-bounds auto`) with the planner's parts timed in place (the
known-state read of the map, the cost grid with its inflation, A*, and the whole `_plan`), each
planned frame listed, and the frame totals' median and mean (the mean counts the planning).
Wall-clock ms; the device synchronised where each part reads its results back (they all do).

Usage: python3 studies/slam_plan_profile.py BACKEND DEVICE EUROC_FOLDER OUT.json
"""

import json
import sys
import tempfile
import time

import numpy as np


def main(backend, device, folder, path):
    from hpec import backends, system
    from hpec.slam import pipeline

    parts = {"known_state": "_known_state", "cost_grid": "cost_grid", "astar": "astar", "plan": "_plan"}
    times = {k: [] for k in parts}
    saved = {k: getattr(pipeline, f) for k, f in parts.items()}

    def timed(name, f):
        def g(*a, **kw):
            t = time.perf_counter()
            r = f(*a, **kw)
            times[name].append((time.perf_counter() - t) * 1e3)
            return r
        return g

    for k, f in parts.items():
        setattr(pipeline, f, timed(k, saved[k]))
    try:
        with tempfile.TemporaryDirectory() as d:
            r = pipeline.run(folder, d, pipeline.SlamParams(backend=backend, device=device, bounds="auto"), write=False)
    finally:
        for k, f in parts.items():
            setattr(pipeline, f, saved[k])
    tot = [t["total"] for t in r["timing"]]
    res = {"device": backends.get_runtime(backend, device).device_name, "backend": backend, "commit": system.commit(),
           "frames": r["frames"], "planned": len(times["plan"]),
           "plan_status": [row["plan"] for row in r["rows"] if row["plan"]],
           **{f"{k}_ms": [round(v, 3) for v in vs] for k, vs in times.items()},
           **{f"{k}_ms_median": float(np.median(vs)) for k, vs in times.items() if vs},
           "total_ms_median": float(np.median(tot)), "total_ms_mean": float(np.mean(tot))}
    print(json.dumps(res, indent=1))
    with open(path, "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main(*sys.argv[1:5])
