"""Where `hpec slam`'s planning time goes, on one backend and device: the EuRoC run (dense box
map, as `hpec bench slam --pipeline-bounds auto`) once per planner, with the planner's parts
timed in place, each planned frame listed, and the frame totals' median and mean (the mean
counts the planning):
- host (A*): the known-state read of the map (device masks and inflation read back), the cost
  grid, A* on the host, and the whole `_plan`;
- device (Taichi / Warp; the wavefront): the masks and inflation on the device, then
  `route_on_masks` (costs, the sweeps until the start's cost settles, the walk down the field),
  its sweep counts, and the whole `_plan`.
Wall-clock ms; the device synchronised where each part reads its results back (they all do).

Usage: python3 studies/slam_plan_profile.py BACKEND DEVICE EUROC_FOLDER OUT.json [host|device|both]
"""

import json
import sys
import tempfile
import time

import numpy as np


def profile(backend, device, folder, on_device: bool) -> dict:
    from hpec.kernels import wavefront
    from hpec.slam import pipeline

    if on_device:
        parts = {"known_masks": (pipeline, "_known_masks"), "route": (wavefront, "route_on_masks"),
                 "plan": (pipeline, "_plan")}
    else:
        parts = {"known_state": (pipeline, "_known_state"), "cost_grid": (pipeline, "cost_grid"),
                 "astar": (pipeline, "astar"), "plan": (pipeline, "_plan")}
    times = {k: [] for k in parts}
    sweeps = []
    saved = {k: getattr(m, f) for k, (m, f) in parts.items()}

    def timed(name, f):
        def g(*a, **kw):
            t = time.perf_counter()
            r = f(*a, **kw)
            times[name].append((time.perf_counter() - t) * 1e3)
            if name == "route":
                sweeps.append(r.sweeps)
            return r
        return g

    for k, (m, f) in parts.items():
        setattr(m, f, timed(k, saved[k]))
    try:
        with tempfile.TemporaryDirectory() as d:
            r = pipeline.run(folder, d, pipeline.SlamParams(backend=backend, device=device, bounds="auto",
                                                            device_plan=on_device), write=False)
    finally:
        for k, (m, f) in parts.items():
            setattr(m, f, saved[k])
    tot = [t["total"] for t in r["timing"]]
    planned = [row for row in r["rows"] if row["plan"]]
    return {"planner": "wavefront on the device" if on_device else "A* on the host",
            "planned": len(times["plan"]), "plan_status": [row["plan"] for row in planned],
            **({"sweeps": sweeps} if on_device else {}),
            **{f"{k}_ms": [round(v, 3) for v in vs] for k, vs in times.items()},
            **{f"{k}_ms_median": float(np.median(vs)) for k, vs in times.items() if vs},
            "path_cost": r["path"]["cost"] if r["path"] and "cost" in r["path"] else None,
            "total_ms_median": float(np.median(tot)), "total_ms_mean": float(np.mean(tot)), "frames": r["frames"]}


def main(backend, device, folder, path, which="both"):
    from hpec import backends, system

    if which not in ("host", "device", "both"):
        raise SystemExit(f"planner must be host, device or both, got {which!r}")
    modes = {"host": [False], "device": [True], "both": [False, True]}[which]
    res = {"device": backends.get_runtime(backend, device).device_name, "backend": backend, "commit": system.commit(),
           "runs": [profile(backend, device, folder, m) for m in modes]}
    print(json.dumps(res, indent=1))
    with open(path, "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main(*sys.argv[1:6])
