"""Where the Taichi SLAM loop's host time goes, by call: `hpec slam`'s loop (dense box or the
block map, the device's defaults) run once to compile, then again with every Taichi kernel call,
ndarray creation, read (to_numpy), write (from_numpy) and fill timed on the wall clock (a read
includes its wait for the device) and summed by kind and by the project function that made it.

    python3 studies/gpu_taichi_host_time.py DEVICE EUROC_FOLDER OUT.json [box|sparse]
"""

import collections
import json
import sys
import tempfile
import time
import traceback


def main(argv):
    if len(argv) not in (3, 4):
        raise SystemExit(__doc__)
    device, folder, path = argv[:3]
    layout = argv[3] if len(argv) == 4 else "sparse"
    if layout not in ("box", "sparse"):
        raise SystemExit(f"layout must be box or sparse, got {layout!r}")
    from hpec import backends, system

    rt = backends.get_runtime("taichi", device)
    ti = backends.import_taichi()
    from taichi.lang import _ndarray, kernel_impl

    totals = collections.defaultdict(lambda: [0, 0.0])
    on = [False]
    depth = [0]  # only the outermost timed call counts (a fill launches a kernel, a read may too)

    def site():
        for f in reversed(traceback.extract_stack(limit=10)[:-2]):
            if "/hpec/" in f.filename and "gpu_taichi_host_time" not in f.filename:
                return f"{f.filename.split('/hpec/')[-1]}:{f.name}"
        return "?"

    def timed(kind, fn, name=None):
        def wrapper(*a, **k):
            if not on[0] or depth[0]:
                return fn(*a, **k)
            depth[0] += 1
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                dt = time.perf_counter() - t0
                depth[0] -= 1
                key = (kind, name(a) if name else "", site())
                totals[key][0] += 1
                totals[key][1] += dt
        return wrapper

    kernel_impl.Kernel.__call__ = timed("launch", kernel_impl.Kernel.__call__, lambda a: a[0].func.__name__)
    for cls in (_ndarray.Ndarray, _ndarray.ScalarNdarray):
        for meth, kind in (("to_numpy", "read"), ("from_numpy", "write"), ("fill", "fill")):
            if meth in cls.__dict__:
                setattr(cls, meth, timed(kind, cls.__dict__[meth]))
    ti.ndarray = timed("create", ti.ndarray)
    from hpec.slam import pipeline

    params = pipeline.SlamParams(backend="taichi", device=device, bounds="auto" if layout == "box" else None)
    with tempfile.TemporaryDirectory() as d:
        pipeline.run(folder, d, params, write=False)  # compiles and loads the kernels
        rt.synchronize()
        on[0] = True
        t0 = time.perf_counter()
        r = pipeline.run(folder, d, params, write=False)
        rt.synchronize()
        wall = time.perf_counter() - t0
        on[0] = False
    frames = int(r["frames"])
    rows = [{"kind": k, "name": n, "site": s, "calls_per_frame": c / frames, "ms_per_frame": 1e3 * t / frames}
            for (k, n, s), (c, t) in totals.items()]
    rows.sort(key=lambda x: -x["ms_per_frame"])
    by_kind = collections.defaultdict(float)
    for x in rows:
        by_kind[x["kind"]] += x["ms_per_frame"]
    out = {"device": rt.device_name, "backend": "taichi", "layout": layout, "commit": system.commit(),
           "frames": frames, "wall_ms_per_frame": 1e3 * wall / frames, "ms_per_frame_by_kind": dict(by_kind),
           "rows": rows}
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print(f"{frames} frames, {1e3 * wall / frames:.2f} ms a frame (instrumented); by kind:",
          ", ".join(f"{k} {v:.2f}" for k, v in sorted(by_kind.items(), key=lambda kv: -kv[1])))
    for x in rows[:30]:
        print(f"{x['ms_per_frame']:7.3f} ms {x['calls_per_frame']:6.2f}/frame  {x['kind']:6s} {x['name']:24s} {x['site']}")


if __name__ == "__main__":
    main(sys.argv[1:])
