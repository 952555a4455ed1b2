"""Where the SLAM pipeline's host time goes: `hpec slam`'s loop (dense box, the device's
defaults) run once to compile and load every kernel, then again under cProfile; writes the
profile and its top functions by own time and by cumulative time.

    python studies/gpu_profile_pipeline.py BACKEND DEVICE EUROC_FOLDER OUT_PREFIX
"""

from __future__ import annotations

import cProfile
import pstats
import sys
import tempfile


def main(argv):
    if len(argv) != 4:
        raise SystemExit(__doc__)
    backend, device, folder, prefix = argv
    from hpec.slam import pipeline

    params = pipeline.SlamParams(backend=backend, device=device, bounds="auto")
    with tempfile.TemporaryDirectory() as d:
        pipeline.run(folder, d, params, write=False)  # compiles and loads the kernels
        prof = cProfile.Profile()
        prof.enable()
        r = pipeline.run(folder, d, params, write=False)
        prof.disable()
    prof.dump_stats(f"{prefix}.prof")
    with open(f"{prefix}.txt", "w") as f:
        f.write(f"{r['frames']} frames, loop wall {r['wall_s'] * 1e3:.1f} ms, setup {r['setup_s'] * 1e3:.1f} ms, "
                f"ahead {r['stereo_ahead']}\n")
        st = pstats.Stats(prof, stream=f)
        st.sort_stats("tottime").print_stats(45)
        st.sort_stats("cumulative").print_stats(70)
    print(f"wrote {prefix}.prof and {prefix}.txt")


if __name__ == "__main__":
    main(sys.argv[1:])
