"""Device memory of each kernel plan on a GPU: the bytes the plan's buffers add up to
(``hpec.profiles.memory.plan_bytes``; the map's own ``memory_bytes``) against the framework's
allocator statistics around the plan's construction and first run (Warp: its CUDA mempool's
current and high-water use) and NVML's used-memory figure for the device (any framework; it
also sees the framework's pools and context, so it bounds from above).

Usage: python3 studies/gpu_memory.py BACKEND OUT.json [DEVICE]   (Taichi: one backend a process)
"""

import json
import sys
import time


def main(backend, path, device="cuda"):
    from fiducial_nav import bench as fb
    from hpec import backends, system
    from hpec.ogrid import OccupancyGrid
    from hpec.ogrid.scenes import synthetic_room
    from hpec.profiles.memory import plan_bytes
    from hpec.profiles.study import _stereo_cases

    rt = backends.get_runtime(backend, device)
    if rt.is_cuda:
        import pynvml

        pynvml.nvmlInit()
        h = pynvml.nvmlDeviceGetHandleByIndex(int(rt.device.split(":")[1]) if ":" in rt.device else 0)
        nvml_used = lambda: pynvml.nvmlDeviceGetMemoryInfo(h).used  # noqa: E731
    else:  # a dry run on the CPU
        nvml_used = lambda: 0  # noqa: E731
    pts, origin = synthetic_room()
    if backend == "warp" and rt.is_cuda:
        import warp as wp

        def pool():
            return wp.get_mempool_used_mem_current(rt.device), wp.get_mempool_used_mem_high(rt.device)
    else:
        def pool():
            return None, None

    def from_case(c):  # the study's / benchmark's case: prepared and run once
        def make():
            st = c.prepare()
            c.run(st)
            return st, plan_bytes(st)["device"]
        return make

    def grid(bounds):
        def make():
            g = OccupancyGrid(0.05, bounds=bounds, backend=backend, device=device)
            g.insert_point_cloud(pts, origin, max_range=5.6)
            return g, g.memory_bytes()
        return make

    box = [origin - 5.8, origin + 5.8]
    cases = [(f"stereo_{c.impl[5:]}", from_case(c)) for c in _stereo_cases(backend, device)]
    cases += [("ogrid_dense_5cm", grid(box)), ("ogrid_sparse_5cm", grid(None))]
    cases += [(f"fiducial_{c.impl}", from_case(c)) for c in fb.kernel_cases(backend, device)]
    out = []
    keep = []
    for name, make in cases:
        rt.synchronize()
        c0, hi0 = pool()
        n0 = nvml_used()
        t = time.perf_counter()
        obj, counted = make()
        rt.synchronize()
        c1, hi1 = pool()
        n1 = nvml_used()
        keep.append(obj)  # held, so the next case's deltas are its own
        row = {"case": name, "backend": rt.backend, "device": rt.device, "device_name": rt.device_name,
               "commit": system.commit(), "plan_bytes": counted, "nvml_used_delta": n1 - n0,
               "seconds": time.perf_counter() - t}
        if c0 is not None:
            row.update(mempool_current_delta=c1 - c0, mempool_high_delta=hi1 - hi0,
                       counted_over_mempool=counted / (c1 - c0) if c1 > c0 else None)
        out.append(row)
        print(json.dumps(row))
    with open(path, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main(*sys.argv[1:])
