"""Where a localisation's time goes on one device: the 3DMatch frame 000001 against the map of
000000 (as ``hpec bench slam``), one ``register`` timed whole with its search on the host
(``on_device=False``) and on the device (Taichi / Warp: rounds queued 4, 8 or 16 between
read-backs), then its inner evaluation split
into the kernel launch + synchronisation, the read-back of the per-chunk rows and the host sum,
the LM loop's count of evaluations, and (Warp) one evaluation with 16 / 4 / 1 points a thread
and the rows summed on the host or the device. Medians of ``N`` runs (default 50), synchronised.

Usage: python3 studies/gpu_localise_profile.py BACKEND DEVICE OUT.json
"""

import json
import statistics
import sys
import time

import numpy as np


def main(backend, device, path, n=50):
    from hpec import backends, system
    from hpec.kernels import register as rk
    from hpec.ogrid import OccupancyGrid, points_from_depth
    from hpec.slam import bench as sb
    from hpec.slam.localise import DistanceField, register

    rt = backends.get_runtime(backend, device)
    K, fr = sb.frames()
    d0, T0 = fr[0]
    grid = OccupancyGrid(sb.RES)
    grid.insert_depth_image(d0, K, T0, max_range=sb.MAX_RANGE)
    field = DistanceField.from_points(grid.occupied_voxels(), sb.RES, backend=backend, device=device)
    pc, _ = points_from_depth(fr[1][0], K, None, stride=sb.STRIDE)
    pc = pc[pc[:, 2] < sb.MAX_RANGE]
    def timed(f):
        ts, r = [], None
        for _ in range(n):
            rt.synchronize()
            t = time.perf_counter()
            r = f()
            rt.synchronize()
            ts.append((time.perf_counter() - t) * 1e3)
        return statistics.median(ts), r

    whole, r = timed(lambda: register(pc, field, T0, backend=backend, device=device, on_device=False))
    evals = r.evaluations
    searches = {}
    if backend != "numpy":
        searches["device_search_register_ms_median"], rd = timed(
            lambda: register(pc, field, T0, backend=backend, device=device, on_device=True))
        assert rd.evaluations == evals and rd.status == r.status, (rd, r)
        kpd = rk.plan(pc, field.buffer(backend, device), field.shape, field.origin, field.resolution,
                      2 * field.resolution, 6 * field.resolution, backend=backend, device=device)
        for batch in (4, 8, 16):
            searches[f"device_search_batch{batch}_ms_median"], _ = timed(
                lambda b=batch: kpd.solve(T0, 1e-6, 30, on_device=True, batch=b))
    kp = rk.plan(pc, field.buffer(backend, device), field.shape, field.origin, field.resolution,
                 2 * field.resolution, 6 * field.resolution, backend=backend, device=device)
    split = {"evaluation": [], "launch_sync": [], "read_back": [], "host_sum": [], "plan": []}
    for _ in range(n):
        t0 = time.perf_counter()
        kp.normal_equations(T0)
        t1 = time.perf_counter()
        split["evaluation"].append((t1 - t0) * 1e3)
        if backend == "warp":
            import warp as wp

            Tm = wp.mat44d(*np.asarray(T0, np.float64).ravel())
            from hpec.kernels.register import _warp as rw

            a = time.perf_counter()
            wp.launch(rw._accumulate, dim=kp.nchunks, inputs=[kp.p, Tm, kp.packed, *kp.args, kp.out, kp.chunk],
                      device=kp.dev)
            rt.synchronize()
            b = time.perf_counter()
            rows = kp.out.numpy()
            c = time.perf_counter()
            rows.sum(axis=0)
            d = time.perf_counter()
            split["launch_sync"].append((b - a) * 1e3)
            split["read_back"].append((c - b) * 1e3)
            split["host_sum"].append((d - c) * 1e3)
        a = time.perf_counter()
        rk.plan(pc, field.buffer(backend, device), field.shape, field.origin, field.resolution, 0.1, 0.3,
                backend=backend, device=device)
        rt.synchronize()
        split["plan"].append((time.perf_counter() - a) * 1e3)
    variants = {}
    if backend == "warp":  # points a thread x where the rows are summed, one evaluation each
        from hpec.kernels.register import _warp as rw

        for chunk, dsum in ((16, False), (16, True), (4, False), (4, True), (1, True)):
            vp = rw.RegisterPlan(rt, np.ascontiguousarray(pc, np.float64), field.buffer(backend, device), field.shape,
                                 field.origin, field.resolution, 2 * field.resolution, 6 * field.resolution,
                                 chunk=chunk, device_sum=dsum)
            vp.normal_equations(T0)
            ts = []
            for _ in range(n):
                a = time.perf_counter()
                vp.normal_equations(T0)
                ts.append((time.perf_counter() - a) * 1e3)
            variants[f"chunk{chunk}_{'device' if dsum else 'host'}_sum_ms_median"] = statistics.median(ts)
    res = {"device": rt.device_name, "backend": backend, "commit": system.commit(), "points": int(pc.shape[0]),
           "runs": n, "register_ms_median": whole, "evaluations_per_register": evals, **searches,
           **{f"{k}_ms_median": statistics.median(v) for k, v in split.items() if v}, **variants}
    print(json.dumps(res, indent=1))
    with open(path, "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main(*sys.argv[1:4])
