"""Which access pattern reaches a GPU's memory bandwidth from Taichi and Warp? (exploration)

Times STREAM triad (a = b + s*c, float32, 3 x 512 MiB) written several ways on one CUDA GPU,
with the same harness as `hpec bench`, next to two peers on the same card: PyTorch's fused
``torch.add(b, c, alpha=s, out=a)`` and a device-to-device ``cudaMemcpy`` (``wp.copy``),
whose bandwidth counts bytes read plus bytes written. PyTorch is used only here, where it
is installed; it is not a dependency of the project.

Run on a GPU machine from the project root:  python3 studies/gpu_stream_variants.py OUT.json
"""

import os
import sys

import numpy as np

from hpec import backends, bench
from hpec.kernels.stream.cost import stream_cost

N = int(os.environ.get("HPEC_VARIANTS_N", 2**27))  # a smaller N and HPEC_VARIANTS_DEVICE=cpu: a dry run
DEVICE = os.environ.get("HPEC_VARIANTS_DEVICE", "cuda")
S = 3.0


def taichi_cases(rt):
    ti = rt.module
    vec = ti.types.ndarray(dtype=ti.f32, ndim=1)
    vec4 = ti.types.ndarray(dtype=ti.types.vector(4, ti.f32), ndim=1)

    def scalar_kernel(block_dim):
        @ti.kernel
        def k(a: vec, b: vec, c: vec, s: ti.f32):
            ti.loop_config(block_dim=block_dim)
            for i in range(a.shape[0]):
                a[i] = b[i] + s * c[i]

        return k

    @ti.kernel
    def k4(a: vec4, b: vec4, c: vec4, s: ti.f32):
        for i in range(a.shape[0]):
            a[i] = b[i] + s * c[i]

    out = []
    for bd in (128, 256, 512, 1024):
        out.append((f"taichi_scalar_bd{bd}", scalar_kernel(bd), 1))
    out.append(("taichi_vec4", k4, 4))
    return out


def make_taichi_case(rt, name, kernel, width, b, c, check):
    ti = rt.module

    def prepare():
        shape = (N // width, width) if width > 1 else (N,)
        dt = ti.types.vector(width, ti.f32) if width > 1 else ti.f32
        arrs = []
        for src in (np.full(N, np.nan, np.float32), b, c):
            arr = ti.ndarray(dt, shape=shape[0])
            arr.from_numpy(src.reshape(shape))
            arrs.append(arr)
        return arrs

    return bench.Case(
        kernel="stream_triad", impl=name, backend="taichi", device=rt.device, device_name=rt.device_name,
        workload=f"n={N}", prepare=prepare, run=lambda st: kernel(st[0], st[1], st[2], S), sync=rt.synchronize,
        fetch=lambda st: st[0].to_numpy().reshape(-1), check=check,
        work=[bench.Work("bandwidth", stream_cost("triad", N).bytes_min / 1e9, "GB/s")], label=name,
    )


def warp_cases(rt, b, c, check):
    wp = rt.module

    @wp.kernel
    def k1(a: wp.array(dtype=wp.float32), b: wp.array(dtype=wp.float32), c: wp.array(dtype=wp.float32), s: wp.float32):
        i = wp.tid()
        a[i] = b[i] + s * c[i]

    @wp.kernel
    def k4(a: wp.array(dtype=wp.vec4), b: wp.array(dtype=wp.vec4), c: wp.array(dtype=wp.vec4), s: wp.float32):
        i = wp.tid()
        a[i] = b[i] + s * c[i]

    def case(name, kernel, width, block_dim):
        def prepare():
            dt = wp.vec4 if width == 4 else wp.float32
            shape = (N // 4, 4) if width == 4 else (N,)
            arrs = [wp.array(x.reshape(shape), dtype=dt, device=rt.device) for x in (np.full(N, np.nan, np.float32), b, c)]
            cmd = wp.launch(kernel, dim=N // width, inputs=[*arrs, S], device=rt.device, block_dim=block_dim, record_cmd=True)
            return arrs, cmd

        return bench.Case(
            kernel="stream_triad", impl=name, backend="warp", device=rt.device, device_name=rt.device_name,
            workload=f"n={N}", prepare=prepare, run=lambda st: st[1].launch(), sync=rt.synchronize,
            fetch=lambda st: st[0][0].numpy().reshape(-1), check=check,
            work=[bench.Work("bandwidth", stream_cost("triad", N).bytes_min / 1e9, "GB/s")], label=name,
        )

    out = [case(f"warp_scalar_bd{bd}", k1, 1, bd) for bd in (128, 256, 512, 1024)]
    out.append(case("warp_vec4_bd256", k4, 4, 256))

    def memcpy_prepare():
        src = wp.array(b, dtype=wp.float32, device=rt.device)
        dst = wp.empty(N, dtype=wp.float32, device=rt.device)
        return src, dst

    out.append(bench.Case(
        kernel="stream_copy", impl="cudaMemcpy", backend="warp", device=rt.device, device_name=rt.device_name,
        workload=f"n={N}", prepare=memcpy_prepare, run=lambda st: wp.copy(st[1], st[0]), sync=rt.synchronize,
        fetch=lambda st: st[1].numpy(), check=lambda got: np.testing.assert_array_equal(got, b),
        work=[bench.Work("bandwidth", stream_cost("copy", N).bytes_min / 1e9, "GB/s")], label="memcpy",
    ))
    return out


def torch_case(b, c, check):
    import torch

    def prepare():
        t = [torch.from_numpy(x).cuda() for x in (np.full(N, np.nan, np.float32), b, c)]
        return t

    return bench.Case(
        kernel="stream_triad", impl="torch.add(alpha)", backend="torch", device="cuda:0",
        device_name=torch.cuda.get_device_name(0), workload=f"n={N}", prepare=prepare,
        run=lambda t: torch.add(t[1], t[2], alpha=S, out=t[0]), sync=torch.cuda.synchronize,
        fetch=lambda t: t[0].cpu().numpy(), check=check,
        work=[bench.Work("bandwidth", stream_cost("triad", N).bytes_min / 1e9, "GB/s")], label="torch",
        versions={"torch": torch.__version__},
    )


def main(path):
    rng = np.random.default_rng(0)
    b = rng.random(N, dtype=np.float32) + 1
    c = rng.random(N, dtype=np.float32) + 1
    want = b + np.float32(S) * c  # float32, rounded twice; FMA results differ by <= 1 ulp

    def check(got):
        np.testing.assert_allclose(got, want, rtol=4e-7, atol=0)

    rows = []
    settings = bench.Settings(repeats=100, min_time=0.5, warmup=3)
    ti_rt = backends.get_runtime("taichi", DEVICE)
    ti_cases = [make_taichi_case(ti_rt, n, k, w, b, c, check) for n, k, w in taichi_cases(ti_rt)]
    rows += bench.measure(ti_cases, settings)
    wp_rt = backends.get_runtime("warp", DEVICE)
    peers = [torch_case(b, c, check)] if DEVICE.startswith("cuda") else []
    rows += bench.measure(warp_cases(wp_rt, b, c, check) + peers, settings)
    bench.write_rows(rows, path)
    print(bench.markdown(rows, metrics=["bandwidth"]))


if __name__ == "__main__":
    main(sys.argv[1])
