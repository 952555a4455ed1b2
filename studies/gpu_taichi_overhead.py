"""Taichi's host costs on one device, for the SLAM loop's per-stage budget: creating an ndarray,
launching a small kernel (1 / 4 / 8 ndarray arguments), reading a small ndarray back, filling one,
a small output as an ndarray read back against a numpy argument, an image written and read by
Taichi's from_numpy / to_numpy against a copy kernel with a numpy argument;
medians of many calls, written as JSON. With ``--sgm`` instead, the words SGM's kernels timed one
by one by Taichi's kernel profiler (640x480, D = 128, 8 paths, 20 frames), printed.

    python3 studies/gpu_taichi_overhead.py DEVICE OUT.json
    python3 studies/gpu_taichi_overhead.py DEVICE --sgm
"""

import json
import sys
import time

import numpy as np


def _median_us(fn, n, sync=None):
    fn()
    if sync:
        sync()
    t = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        if sync:
            sync()
        t.append(time.perf_counter() - t0)
    return float(np.median(t) * 1e6)


def overheads(device, path):
    from hpec import backends, system

    rt = backends.get_runtime("taichi", device)
    ti = backends.import_taichi()
    nd = ti.types.ndarray(dtype=ti.f32, ndim=1)

    @ti.kernel
    def k1(a: nd, s: ti.f32):
        for i in range(32):
            a[i] += s

    @ti.kernel
    def k4(a: nd, b: nd, c: nd, d: nd, s: ti.f32):
        for i in range(32):
            a[i] += b[i] + c[i] + d[i] + s

    @ti.kernel
    def k8(a: nd, b: nd, c: nd, d: nd, e: nd, f: nd, g: nd, h: nd, s: ti.f32):
        for i in range(32):
            a[i] += b[i] + c[i] + d[i] + e[i] + f[i] + g[i] + h[i] + s

    @ti.kernel
    def small_out(a: nd, out: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        # a small output, as the map's bounding boxes and counters: set, then atomics over a
        for k in range(6):
            out[k] = 0
        for i in range(32):
            ti.atomic_max(out[i % 6], ti.cast(a[i], ti.i32))

    def out_ndarray():  # the output as an ndarray: created, written by the kernel, read back
        o = ti.ndarray(ti.i32, shape=6)
        small_out(arrs[0], o)
        return o.to_numpy()

    def out_numpy():  # the output as a numpy argument (copied to a GPU and back within the launch)
        o = np.empty(6, np.int32)
        small_out(arrs[0], o)
        return o

    arrs = [ti.ndarray(ti.f32, shape=1024) for _ in range(8)]
    sync = rt.synchronize
    out = {"device": rt.device_name, "backend": "taichi", "commit": system.commit(), "unit": "us, median", "rows": {}}
    r = out["rows"]
    for n in (1_000, 1_000_000, 30_000_000):
        r[f"ndarray f32 x {n}"] = _median_us(lambda n=n: ti.ndarray(ti.f32, shape=n), 30, sync)
    r["launch, 1 ndarray"] = _median_us(lambda: k1(arrs[0], 1.0), 300)
    r["launch, 4 ndarrays"] = _median_us(lambda: k4(*arrs[:4], 1.0), 300)
    r["launch, 8 ndarrays"] = _median_us(lambda: k8(*arrs, 1.0), 300)
    r["launch + sync, 4 ndarrays"] = _median_us(lambda: k4(*arrs[:4], 1.0), 300, sync)
    r["to_numpy, 1024 f32"] = _median_us(lambda: arrs[0].to_numpy(), 300)
    r["fill(0), 1e6 u8"] = _median_us(lambda a=ti.ndarray(ti.u8, shape=1_000_000): a.fill(0), 100, sync)
    assert np.array_equal(out_ndarray(), out_numpy())
    r["small output: ndarray created + launch + to_numpy"] = _median_us(out_ndarray, 300)
    r["small output: numpy argument + launch"] = _median_us(out_numpy, 300)
    from hpec.kernels import _taichi_host as host  # its copy kernels, with a numpy argument on any arch

    img, nd_img = np.zeros((480, 640), np.uint8), ti.ndarray(ti.u8, shape=(480, 640))
    r["write 480x640 u8: Taichi's from_numpy"] = _median_us(lambda: nd_img.from_numpy(img), 100, sync)
    r["write 480x640 u8: copy kernel, numpy argument"] = _median_us(lambda: host._copy(img, nd_img), 100, sync)
    r["read 480x640 u8: Taichi's to_numpy"] = _median_us(lambda: nd_img.to_numpy(), 100)
    r["read 480x640 u8: copy kernel into a numpy argument"] = _median_us(lambda: host._copy(nd_img, img), 100, sync)
    for k, v in r.items():
        print(f"{v:10.1f} us  {k}")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)


def sgm_profile(device):
    import taichi as ti

    init = ti.init
    ti.init = lambda *a, **k: init(*a, **{**k, "kernel_profiler": True})
    from hpec import backends
    from hpec.stereo import SGMParams, make_plan
    from hpec.stereo.data import euroc_640x480

    rt = backends.get_runtime("taichi", device)
    left, right = euroc_640x480()
    plan = make_plan("sgm", left.shape, 0, 128, SGMParams(paths=8), backend="taichi", device=device)
    plan.upload(left, right)
    plan.run()
    rt.synchronize()
    ti.profiler.clear_kernel_profiler_info()
    for _ in range(20):
        plan.run()
    rt.synchronize()
    print("layout", plan.aggregation)
    ti.profiler.print_kernel_profiler_info("count")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    if sys.argv[2] == "--sgm":
        sgm_profile(sys.argv[1])
    else:
        overheads(sys.argv[1], sys.argv[2])
