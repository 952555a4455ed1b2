"""The SLAM pipeline's GPU time by kernel (Warp on CUDA): `hpec slam`'s loop (dense box, the
device's defaults) run once to compile and load every kernel, then again under Warp's CUDA
activity timing; writes each kernel's (and copy's, memset's) total GPU time a frame, so the
stages' host times (`bench slam --pipeline`'s stages_ms) can be split into what the card computes
and what the host spends launching and waiting. Kernels inside a CUDA graph (the SGM plan's)
are not seen by the timer: the stereo's GPU time is not in the table.

    python studies/gpu_pipeline_kernels.py EUROC_FOLDER OUT.json
(HPEC_GPU_DEVICE=cpu for a dry run here: no times there; HPEC_PIPELINE_BOUNDS=none runs the
unbounded block-sparse map, `hpec slam`'s default, instead of the dense box)
"""

from __future__ import annotations

import json
import os
import sys
import tempfile


def main(argv):
    if len(argv) != 2:
        raise SystemExit(__doc__)
    folder, path = argv
    import warp as wp

    from hpec.slam import pipeline

    bounds = os.environ.get("HPEC_PIPELINE_BOUNDS", "auto")
    if bounds not in ("auto", "none"):
        raise SystemExit(f"HPEC_PIPELINE_BOUNDS must be auto or none, got {bounds!r}")
    params = pipeline.SlamParams(backend="warp", device=os.environ.get("HPEC_GPU_DEVICE", "cuda"),
                                   bounds=None if bounds == "none" else "auto")
    with tempfile.TemporaryDirectory() as d:
        pipeline.run(folder, d, params, write=False)  # compiles and loads the kernels
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_MEMCPY | wp.TIMING_MEMSET)
        r = pipeline.run(folder, d, params, write=False)
        got = wp.timing_end()
    n = r["frames"]
    per, calls = {}, {}
    for e in got:
        name = e.name.split(" ")[-1] if e.name.startswith("forward kernel") else e.name
        per[name] = per.get(name, 0.0) + e.elapsed / n
        calls[name] = calls.get(name, 0) + 1
    per = dict(sorted(per.items(), key=lambda kv: -kv[1]))
    stage_means = {k: sum(t[k] for t in r["timing"][1:]) / max(1, n - 1) for k in r["timing"][0] if k != "frame"}
    out = {"map": "block-sparse (unbounded)" if params.bounds is None else "dense box (auto)", "frames": n,
           "wall_ms_per_frame_timed": r["wall_s"] * 1e3 / n, "gpu_ms_per_frame": per,
           "launches_per_frame": {k: calls[k] / n for k in per}, "gpu_ms_per_frame_sum": sum(per.values()),
           "host_stage_ms_mean_frames_1_on": stage_means,
           "note": "SGM's kernels run in a CUDA graph, which the activity timer does not see"}
    print(f"{n} frames; GPU time seen {out['gpu_ms_per_frame_sum']:.3f} ms a frame (SGM graph not seen), "
          f"timed wall {out['wall_ms_per_frame_timed']:.3f} ms a frame")
    for k, v in per.items():
        print(f"  {v:8.4f} ms  {out['launches_per_frame'][k]:5.1f}x  {k}")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
