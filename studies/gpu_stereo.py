"""Stereo on one device: agreement with the numpy reference and timing, 640x480, 128 disparities.

The input is the first EuRoC pair, rectified and centre-cropped to 640x480 (real texture, as
the libSGM anchor figures are for 640x480). For each of SGM 8 paths, SGM 4 paths and BM the
script checks the device's int16 disparity against numpy's bit for bit, then times it with
the harness (GPU-resident input and output: ``run`` launches only, synchronised).

Usage (project root):  python3 studies/gpu_stereo.py BACKEND OUT.json [DEVICE]
Without OpenCV there:   python3 studies/gpu_stereo.py --save-pair PAIR.npz   (here), then
                        HPEC_STEREO_PAIR=PAIR.npz python3 studies/gpu_stereo.py BACKEND OUT.json
A dry run on a CPU:     HPEC_STEREO_DISPARITIES=16 python3 studies/gpu_stereo.py taichi /tmp/x.json cpu
Some cases only:        HPEC_STEREO_ONLY=hpec_sgm8,hpec_sgm8_lanes (impl names as in the output)
"""

import dataclasses
import os
import sys

import numpy as np

from hpec import backends, bench
from hpec.kernels._bench import versions_for
from hpec.profiles import study
from hpec.stereo import BMParams, SGMParams, make_plan
from hpec.stereo.data import euroc_640x480

ND = int(os.environ.get("HPEC_STEREO_DISPARITIES", 128))


def main(backend, path, device="cuda"):
    rt = backends.get_runtime(backend, device)
    left, right = euroc_640x480()
    configs = [("sgm", SGMParams(paths=8), {}), ("sgm", SGMParams(paths=4), {}), ("bm", BMParams(block_size=9), {})]
    if backend == "warp" and rt.is_cuda:  # other Warp SGMPlan options, for an A/B in the same run (the graph made no difference, 2026-12-15)
        p8, p4 = SGMParams(paths=8), SGMParams(paths=4)
        # "auto" is shfl on CUDA (since 2026-12-15): the lanes layout it replaced, beside it
        # "words" (consecutive disparities a lane as 32-bit words, 2026-12-18) for the A/B against shfl
        configs += [("sgm", p8, {"aggregation": "words"}), ("sgm", p4, {"aggregation": "words"}),
                    ("sgm", p8, {"aggregation": "lanes"}), ("sgm", p4, {"aggregation": "lanes"}),
                    ("sgm", p8, {"aggregation": "shfl", "shfl_block": 32}), ("sgm", p8, {"cost_words": False}),
                    ("sgm", p8, {"aggregation": "tile"}), ("sgm", p4, {"aggregation": "tile"})]
    if backend == "taichi" and rt.is_cuda:  # "auto" is words on CUDA (2026-12-22): the tile layout it replaced, beside it
        configs += [("sgm", SGMParams(paths=8), {"aggregation": "tile"}), ("sgm", SGMParams(paths=4), {"aggregation": "tile"})]
    only = [v for v in os.environ.get("HPEC_STEREO_ONLY", "").split(",") if v]  # impl names to keep (all if unset)
    cases, agree, refs = [], {}, {}
    for method, params, opts in configs:
        impl = (f"hpec_sgm{params.paths}" if method == "sgm" else "hpec_bm") + "".join(
            f"_{v}" if k == "aggregation" else f"_{k}{v}" for k, v in opts.items())
        if only and impl not in only:
            continue  # before its numpy reference: that costs seconds of a short lease
        if (method, params) not in refs:  # the numpy reference once per configuration
            ref = make_plan(method, left.shape, 0, ND, params)
            ref.upload(left, right)
            ref.run()
            refs[method, params] = ref.fetch()
        want = refs[method, params]

        case_params = {"method": method, "num_disparities": ND, "aggregation": "auto", **opts,
                       **dataclasses.asdict(params), **rt.notes}

        def prepare(method=method, params=params, opts=opts, case_params=case_params):
            if opts:
                import importlib

                mod = importlib.import_module(f"hpec.kernels.sgm._{backend}")
                plan = mod.SGMPlan(rt, left.shape, 0, ND, params, **opts)
            else:
                plan = make_plan(method, left.shape, 0, ND, params, backend=backend, device=device)
            plan.upload(left, right)
            study.record_layout(case_params, plan)  # the layout "auto" resolved to, for the study's cost model
            return plan

        def check(got, want=want, impl=impl):
            diff = int(np.count_nonzero(got != want))
            agree[impl] = diff
            assert diff == 0, f"{diff} of {want.size} disparities differ from numpy"

        cases.append(bench.Case(
            kernel="stereo", impl=impl, backend=backend, device=rt.device, device_name=rt.device_name,
            workload=f"euroc 640x480 D={ND}", prepare=prepare, run=lambda p: p.run(), sync=rt.synchronize,
            fetch=lambda p: p.fetch(), check=check, threads=rt.threads, versions=versions_for(backend),
            init_s=rt.init_s, label=impl,
            params=case_params))
    reps = int(os.environ.get("HPEC_STEREO_REPEATS", 10))
    rows = bench.measure(cases, bench.Settings(repeats=reps, min_time=float(os.environ.get("HPEC_STEREO_MIN_TIME", 1.0)), warmup=1))
    bench.write_rows(rows, path)
    print(bench.markdown(rows, metrics=["ms_median", "first_call_time"]))
    print("differences from numpy:", agree)
    if backend == "warp" and rt.is_cuda:
        kernel_times(cases, rt, path)


def kernel_times(cases, rt, path, runs: int = 20):
    """Warp on CUDA: each kernel's GPU time per frame (CUDA activity timing, mean of ``runs``
    frames), written beside ``path`` as ``*_kernels.json`` and printed: where a frame goes."""
    import json

    import warp as wp

    table = {}
    for c in cases:
        plan = c.prepare()
        if getattr(plan, "use_graph", False):  # Warp's timer sees eager launches, not a graph's kernels
            plan.use_graph = False
        plan.run()
        rt.synchronize()
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
        for _ in range(runs):
            plan.run()
        res = wp.timing_end()
        per = {}
        for r in res:
            per[r.name] = per.get(r.name, 0.0) + r.elapsed / runs
        table[c.impl] = dict(sorted(per.items(), key=lambda kv: -kv[1]))
        print(f"{c.impl}: GPU kernel time {sum(per.values()):.3f} ms a frame")
        for name, ms in table[c.impl].items():
            print(f"  {ms:8.3f} ms  {name}")
    out = path[:-5] + "_kernels.json" if path.endswith(".json") else path + "_kernels.json"
    with open(out, "w") as f:
        json.dump({"device": rt.device_name, "runs": runs, "ms_per_frame": table}, f, indent=1)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--save-pair"]:
        left, right = euroc_640x480()
        np.savez_compressed(sys.argv[2], left=left, right=right)
    else:
        main(*sys.argv[1:])
