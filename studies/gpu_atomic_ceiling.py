"""The atomic-minimum ceiling of one device, for the roofline of the SGM selection's right-view
winner (``atomic_min`` operations in ``hpec/kernels/sgm/cost.py``): Taichi kernels doing nothing but
32-bit atomic minima, (a) in the words selection's pattern (640x480 pixels x 128 disparities:
pixel (y, x) and disparity k update right pixel (y, x - k), consecutive threads consecutive k, so
each right pixel takes up to 128 updates from as many left pixels) and (b) on distinct addresses
(no two updates to one word), each beside (c) plain stores of the same count (what the memory
system gives without the atomics). Medians of 20 synchronised launches, written as JSON rows
(kernel ``atomic_min``, metric ``throughput`` in G updates/s).

    python3 studies/gpu_atomic_ceiling.py DEVICE OUT.json      (Taichi: cpu or cuda)
"""

import json
import sys
import time

import numpy as np


def main(device, path, h=480, w=640, nd=128):
    from hpec import backends, system

    rt = backends.get_runtime("taichi", device)
    ti = backends.import_taichi()
    i32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
    i32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)

    @ti.kernel
    def scatter(rpack: i32_2, nd: ti.i32):
        for y, x, k in ti.ndrange(rpack.shape[0], rpack.shape[1], nd):
            xr = x - k
            if xr >= 0:
                code = (((x * 31 + k * 17 + y) & 1023) << 10) | k  # a summed cost over the disparity index
                ti.atomic_min(rpack[y, xr], code)

    @ti.kernel
    def distinct(a: i32_1):
        for i in range(a.shape[0]):
            ti.atomic_min(a[i], (i * 31) & 1048575)

    @ti.kernel
    def stores(a: i32_1):
        for i in range(a.shape[0]):
            a[i] = (i * 31) & 1048575

    n_scatter = sum(max(0, w - k) for k in range(nd)) * h  # the updates that land inside the image
    rpack = ti.ndarray(ti.i32, shape=(h, w))
    flat = ti.ndarray(ti.i32, shape=h * w * nd)
    cases = {
        f"right-view scatter {w}x{h}x{nd}": (lambda: scatter(rpack, nd), n_scatter),
        f"distinct addresses, {h * w * nd} words": (lambda: distinct(flat), h * w * nd),
        f"plain stores, {h * w * nd} words": (lambda: stores(flat), h * w * nd),
    }
    base = {"kernel": "atomic_min", "impl": "taichi", "backend": "taichi", "device": rt.device,
            "device_name": rt.device_name, "commit": system.commit(), "host": system.host(),
            "threads": rt.threads}
    rows = []
    for name, (fn, updates) in cases.items():
        fn()
        rt.synchronize()
        t = []
        for _ in range(20):
            t0 = time.perf_counter()
            fn()
            rt.synchronize()
            t.append(time.perf_counter() - t0)
        ms = float(np.median(t) * 1e3)
        for metric, value, unit in (("time", ms, "ms"), ("throughput", updates / (ms * 1e-3) / 1e9, "G updates/s")):
            rows.append({**base, "workload": name, "metric": metric, "value": value, "unit": unit, "repeats": 20,
                         "params": json.dumps({"updates": int(updates)})})
        print(f"{ms:9.3f} ms  {updates / (ms * 1e-3) / 1e9:8.2f} G updates/s  {name}")
    with open(path, "w") as f:
        json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main(*sys.argv[1:3])
