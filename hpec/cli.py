"""The `hpec` command line: parse, call the library, print. Heavy imports happen inside commands."""

from __future__ import annotations

import argparse
import json
import sys

BACKEND_CHOICES = ("numpy", "taichi", "warp", "all")
RECTIFY = {"auto": None, "host": False, "device": True}  # --rectify -> SlamParams.device_rectify
SEARCH = PLAN = RECTIFY  # --search, --plan -> SlamParams.device_search, device_plan: the same three choices
AHEAD = {"auto": None, "off": False, "on": True}  # --ahead -> SlamParams.stereo_ahead


def _checked(convert, ok, expected: str):
    """An argparse type: ``convert`` the text, then require ``ok(value)``; errors say ``expected``."""

    def parse(text: str):
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v

    return parse


_positive_int = _checked(int, lambda v: v >= 1, "a positive integer")
_nonneg_int = _checked(int, lambda v: v >= 0, "an integer >= 0")
_nonneg_float = _checked(float, lambda v: 0 <= v < float("inf"), "a finite number of seconds >= 0")
# --field-radius: 'exact' (None) or a whole number of voxels (SlamParams checks its range)
_field_radius = _checked(lambda t: None if t == "exact" else int(t), lambda v: True, "'exact' or a whole number of voxels")


def _add_bench_options(p: argparse.ArgumentParser, size: bool = True) -> None:
    p.add_argument("--backend", default="all", choices=BACKEND_CHOICES, help="backend to time (default: all)")
    p.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N (default: cpu)")
    if size:
        p.add_argument("--size", type=_positive_int, default=None, help="elements per array (default: per device)")
    p.add_argument("--repeats", type=_positive_int, default=10, help="timed runs per case, at least (default: 10)")
    p.add_argument("--min-time", type=_nonneg_float, default=0.5, help="timed seconds, all cases together, at least (default: 0.5)")
    p.add_argument("--warmup", type=_nonneg_int, default=2, help="untimed runs after the first call (default: 2)")
    p.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    p.add_argument("--csv", metavar="FILE", help="write the rows as CSV")
    p.add_argument("--parquet", metavar="FILE", help="write the rows as Parquet")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hpec", description="Navigation kernels on numpy, Taichi and Warp, measured.")
    sub = parser.add_subparsers(dest="command", required=True)

    info = sub.add_parser("info", help="backends and devices available here, with versions and hardware")
    info.add_argument("--json", action="store_true", help="print JSON instead of tables")

    sm = sub.add_parser("stereo", help="disparity of a rectified pair: PFM, 16-bit PNG (x16) and a preview PNG")
    sm.add_argument("left")
    sm.add_argument("right")
    sm.add_argument("-o", "--out", required=True, help="output folder (made if missing)")
    sm.add_argument("--method", default="sgm", choices=("sgm", "bm"))
    sm.add_argument("--block-size", type=_positive_int, default=None, help="BM window (default: OpenCV's 21)")
    sm.add_argument("--num-disparities", type=_positive_int, default=64)
    sm.add_argument("--min-disparity", type=int, default=0)
    sm.add_argument("--paths", type=int, default=8, choices=(4, 8))
    sm.add_argument("--p1", type=_nonneg_int, default=None, help="SGM P1 (default: libSGM's 10)")
    sm.add_argument("--p2", type=_nonneg_int, default=None, help="SGM P2 (default: libSGM's 120)")
    sm.add_argument("--census", default="9x7", help="census window WxH, odd sides (default: 9x7)")
    sm.add_argument("--backend", default="numpy", choices=("numpy", "taichi", "warp"))
    sm.add_argument("--device", default="cpu")

    sy = sub.add_parser("study", help="the processor trade study: measure here, predict everywhere, write tables and figures")
    sy.add_argument("--kernels", default=",".join(("stream", "peak", "stereo", "ogrid", "fiducial")),
                    help="comma-separated among stream, peak, stereo, ogrid, fiducial (default: all)")
    sy.add_argument("--backends", default="taichi", help="comma-separated backends to measure (default: taichi)")
    sy.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N (default: cpu)")
    sy.add_argument("--processors", default=None, help="comma-separated catalogue keys (default: all)")
    sy.add_argument("--quick", action="store_true", help="one timed run per case, small ceilings workloads")
    sy.add_argument("--merge", nargs="*", default=None, metavar="FILE",
                    help="results files (JSON/CSV/Parquet rows, globs) to merge; default: the GPU results committed "
                         "under studies/results/; give none to merge nothing")
    sy.add_argument("--cpu-power", type=float, default=None, metavar="W",
                    help="this CPU's power, to model its energy per frame (default: unknown)")
    sy.add_argument("-o", "--out", default="results", help="folder for study-<timestamp>/ (default: results)")

    sl = sub.add_parser("slam", help="stereo or RGB-D folder -> localise -> map -> plan; trajectory, map, timings, figure")
    sl.add_argument("source", help="a EuRoC folder (mav0/...) or an RGB-D folder in the 3DMatch layout")
    sl.add_argument("-o", "--out", required=True)
    sl.add_argument("--backend", default="taichi", choices=("numpy", "taichi", "warp"))
    sl.add_argument("--device", default="cpu")
    sl.add_argument("--resolution", type=float, default=0.05)
    sl.add_argument("--max-range", type=float, default=5.0)
    sl.add_argument("--num-disparities", type=_positive_int, default=64)
    sl.add_argument("--plan-every", type=_positive_int, default=5)
    sl.add_argument("--paths", type=int, default=8, choices=(4, 8), help="SGM aggregation paths (default: 8)")
    sl.add_argument("--goal", default=None, help="x,y,z in the world frame, metres (default: 1.5 m ahead of the first camera); write --goal=-1,0,2 when x is negative")
    sl.add_argument("--unknown", default="penalised", choices=("free", "occupied", "penalised"))
    sl.add_argument("--step-tol", type=float, default=1e-4,
                    help="the localiser stops when a Levenberg-Marquardt step is below this, radians and metres "
                         "(default: 1e-4)")
    sl.add_argument("--rectify", choices=("auto", "host", "device"), default="auto",
                    help="stereo rectification: OpenCV on the host, or the backend's remap kernel on its device "
                         "(Taichi / Warp; bit for bit the same); auto: the device on CUDA (default: auto)")
    sl.add_argument("--search", choices=("auto", "host", "device"), default="auto",
                    help="the localiser's Levenberg-Marquardt search: its 6x6 steps on the host between evaluations, "
                         "or the whole search on the backend's device (Taichi / Warp); auto: the device for Taichi "
                         "and on CUDA (default: auto)")
    sl.add_argument("--plan", choices=("auto", "host", "device"), default="auto",
                    help="the planner: A* on the host over a cost grid read back, or the wavefront on the backend's "
                         "device (Taichi / Warp; the same optimal cost); auto: the device on CUDA (default: auto)")
    sl.add_argument("--ahead", choices=("auto", "off", "on"), default="auto",
                    help="match the next stereo pair while this frame is localised and mapped (needs device "
                         "rectification): on a second CUDA stream with Warp on CUDA, in order elsewhere (the same "
                         "results); auto: on for Warp on CUDA (measured faster on an H100), off elsewhere (default: auto)")
    sl.add_argument("--field-radius", default="exact", type=_field_radius,
                    help="the localiser's distance field truncated this many voxels out (a thread a voxel; the "
                         "localiser's results are the exact field's while it is >= 9: less GPU time, more CPU "
                         "time), or 'exact' (default: exact)")
    sl.add_argument("--bounds", default=None,
                    help="the map as a dense box on the backend's device: 'auto' (first camera +- max range + 2 m) "
                         "or x0,y0,z0,x1,y1,z1 metres, --bounds=-5,... when x0 is negative (default: unbounded, block-sparse)")

    bench = sub.add_parser("bench", help="time a kernel against its anchor")
    bsub = bench.add_subparsers(dest="kernel", required=True)
    stream = bsub.add_parser("stream", help="STREAM bandwidth ceiling (float32 triad or copy)")
    stream.add_argument("--op", default="triad", choices=("triad", "copy"), help="STREAM kernel (default: triad)")
    _add_bench_options(stream)
    peak = bsub.add_parser("peak", help="float32 compute ceiling (independent FMA chains)")
    peak.add_argument("--iterations", type=_positive_int, default=None, help="FMA steps per chain (default: per device)")
    _add_bench_options(peak)
    st = bsub.add_parser("stereo", help="SGM against OpenCV StereoBM / StereoSGBM, timed and scored on real pairs")
    st.add_argument("--scene", default="motorcycle", choices=("motorcycle", "tsukuba", "venus", "teddy", "cones", "all"))
    st.add_argument("--method", default="sgm", choices=("sgm", "bm"), help="the project's method (default: sgm)")
    st.add_argument("--paths", type=int, default=8, choices=(4, 8), help="SGM aggregation paths (default: 8)")
    st.add_argument("--num-disparities", type=_positive_int, default=64, help="disparities searched (default: 64)")
    _add_bench_options(st, size=False)
    og = bsub.add_parser("ogrid", help="scan insertion against OctoMap (pyoctomap), timed and scored voxel by voxel")
    og.add_argument("--scene", default="synthetic", choices=("synthetic", "scan", "3dmatch"))
    og.add_argument("--resolution", type=float, default=0.05, help="voxel size in metres (default: 0.05)")
    og.add_argument("--max-range", type=float, default=-1.0, help="metres; < 0: unlimited (default)")
    og.add_argument("--layout", default="both", choices=("sparse", "dense", "both"),
                    help="map layout: sparse (unbounded: block-sparse on Taichi / Warp, host-merged keys on "
                         "numpy), dense (a box around the scan) or both")
    _add_bench_options(og, size=False)
    nw = bsub.add_parser("network", help="Goggles image frames over loopback TCP: rate, bandwidth, compression")
    nw.add_argument("--seconds", type=_nonneg_float, default=3.0, help="streaming time per configuration (default 3)")
    nw.add_argument("--rate", type=float, default=10.0, help="frame pairs per second (default 10)")
    nw.add_argument("--json", metavar="FILE")
    nw.add_argument("--csv", metavar="FILE")
    sl = bsub.add_parser("slam", help="localisation against the occupancy grid's distance field vs Open3D ICP (3DMatch)")
    sl.add_argument("--pipeline", default=None, metavar="FOLDER",
                    help="also run hpec slam on FOLDER (EuRoC or 3DMatch layout) and add its per-stage ms_median rows")
    sl.add_argument("--pipeline-bounds", default=None, metavar="auto",
                    help="the pipeline's map: 'auto' (a dense box around the first camera) or unbounded (default)")
    sl.add_argument("--pipeline-rectify", choices=("auto", "host", "device"), default="auto",
                    help="the pipeline's stereo rectification, as hpec slam --rectify (default: auto)")
    sl.add_argument("--pipeline-search", choices=("auto", "host", "device"), default="auto",
                    help="the pipeline's localiser search, as hpec slam --search (default: auto)")
    sl.add_argument("--pipeline-plan", choices=("auto", "host", "device"), default="auto",
                    help="the pipeline's planner, as hpec slam --plan (default: auto)")
    sl.add_argument("--pipeline-ahead", choices=("auto", "off", "on"), default="auto",
                    help="the pipeline's stereo one pair ahead, as hpec slam --ahead (default: auto)")
    sl.add_argument("--pipeline-field-radius", default="exact", type=_field_radius,
                    help="the pipeline's distance field, as hpec slam --field-radius (default: exact)")
    sl.add_argument("--pipeline-no-warmup", action="store_true",
                    help="time the pipeline's first run (kernels compiled and loaded on its first frames) instead "
                         "of a second run after a discarded one")
    sl.add_argument("--no-icp", action="store_true",
                    help="leave out the Open3D ICP anchor (a machine without Open3D, e.g. the GPU machine)")
    _add_bench_options(sl, size=False)
    fd = bsub.add_parser("fiducial", help="detect + pose + MEKF on one 640x480 frame against OpenCV ArUco detectMarkers")
    fd.add_argument("--pose-iterations", type=_positive_int, default=2,
                    help="Haralick iterations per tracked frame (default: 2, as on the Goggles)")
    _add_bench_options(fd, size=False)
    return parser


def _cmd_stereo(args) -> int:
    from pathlib import Path

    import numpy as np

    from hpec import stereo
    from hpec.stereo import io

    try:
        cw, ch = (int(v) for v in args.census.lower().split("x"))
    except ValueError:
        raise ValueError(f"--census must look like 9x7, got {args.census!r}") from None
    if args.method == "sgm":
        defaults = stereo.SGMParams()
        params = stereo.SGMParams(census_width=cw, census_height=ch, paths=args.paths,
                                  p1=defaults.p1 if args.p1 is None else args.p1, p2=defaults.p2 if args.p2 is None else args.p2)
    else:
        params = stereo.BMParams() if args.block_size is None else stereo.BMParams(block_size=args.block_size)
    left, right = io.read_image(args.left), io.read_image(args.right)
    disp = stereo.match(left, right, method=args.method, num_disparities=args.num_disparities,
                        min_disparity=args.min_disparity, params=params, backend=args.backend, device=args.device)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    io.write_pfm(out / "disparity.pfm", disp)
    io.write_png16(out / "disparity16.png", disp)
    io.write_preview(out / "preview.png", disp, args.min_disparity + args.num_disparities)
    valid = float(np.isfinite(disp).mean() * 100)
    print(f"{out / 'disparity.pfm'}: {disp.shape[1]}x{disp.shape[0]}, {valid:.1f} % valid; also disparity16.png, preview.png")
    return 0


def _cmd_slam(args) -> int:
    import numpy as np

    from hpec import backends
    from hpec.slam import pipeline

    goal = None
    if args.goal is not None:
        try:
            goal = tuple(float(v) for v in args.goal.split(","))
        except ValueError:
            goal = ()
        if len(goal) != 3:
            raise ValueError(f"--goal must be x,y,z, got {args.goal!r}")
    bounds = args.bounds
    if bounds is not None and bounds != "auto":
        try:
            bounds = tuple(float(v) for v in bounds.split(","))
        except ValueError:
            raise ValueError(f"--bounds must be 'auto' or x0,y0,z0,x1,y1,z1, got {args.bounds!r}") from None
    params = pipeline.SlamParams(resolution=args.resolution, max_range=args.max_range, bounds=bounds,
                                 num_disparities=args.num_disparities, paths=args.paths,
                                 plan_every=args.plan_every, goal=goal,
                                 unknown=args.unknown, backend=args.backend,
                                 device=backends.normalize_device(args.device),
                                 device_rectify=RECTIFY[args.rectify], step_tol=args.step_tol,
                                 device_search=SEARCH[args.search], device_plan=PLAN[args.plan],
                                 stereo_ahead=AHEAD[args.ahead], field_radius=args.field_radius)

    def progress(i, n, status):
        print(f"frame {i}/{n}: {status}", file=sys.stderr, flush=True)

    r = pipeline.run(args.source, args.out, params, progress)
    tim = r["timing"]
    stages = list(pipeline.STAGES) + ["total"]
    print("| stage | ms median per frame |\n|---|---|")
    for s in stages:
        v = [t[s] for t in tim if t[s] > 0]
        print(f"| {s} | {np.median(v) if v else 0:.1f} |")
    print(f"{r['frames']} frames: {r['localised']} localised, {r['diverged']} diverged (not integrated); "
          f"last plan: {r['path']['status'] if r['path'] else 'none'}")
    chk = pipeline.gyro_rotation_check(r)
    if chk:
        print(f"rotation first -> last frame: estimated {chk['estimated_deg']:.2f} deg, integrated gyro "
              f"{chk['gyro_deg']:.2f} deg, difference {chk['difference_deg']:.2f} deg over {chk['seconds']:.2f} s")
    print(f"wrote {args.out}/ (trajectory.tum, map.npz, map.bt, map_occupied.ply, timing.csv, frames.csv, map.png)")
    return 0


def _cmd_study(args) -> int:
    from hpec import backends
    from hpec.profiles import study

    split = lambda v: tuple(x.strip() for x in v.split(",") if x.strip())  # noqa: E731
    opts = study.StudyOptions(kernels=split(args.kernels), backends=split(args.backends),
                              device=backends.normalize_device(args.device),
                              processors=split(args.processors) if args.processors else None, quick=args.quick,
                              merge=tuple(args.merge) if args.merge is not None else None, cpu_power_w=args.cpu_power)
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=1, desc="study", file=sys.stderr)

    def progress(i, n, name):
        if bar is not None:
            bar.total = n
            bar.n = i
            bar.set_postfix_str(name)
            bar.refresh()
        else:
            print(f"study: {i}/{n} {name}", file=sys.stderr, flush=True)

    out, headline = study.run(opts, args.out, progress)
    if bar is not None:
        bar.close()
    print(headline, end="")
    print(f"wrote {out}/ (README.md, tables, figures, measurements)")
    return 0


def _cmd_info(args) -> int:
    from hpec import system

    d = system.describe()
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    print("| backend | device | available | threads | why |\n|---|---|---|---|---|")
    for t in d["targets"]:
        threads = t["threads"] if t["threads"] is not None else "-"
        print(f"| {t['backend']} | {t['device']} | {'yes' if t['available'] else 'no'} | {threads} | {t['reason']} |")
    h = d["host"]
    print(f"\nhost {h['hostname']}: {h['cpu_model']}, {h['cpu_threads']} hardware threads, "
          f"{(h['memory_bytes'] or 0) / 2**30:.1f} GiB, caches "
          + ", ".join(f"{k} {v // 1024} KiB" for k, v in h["caches_bytes"].items()))
    print("threads: numpy 1 (ufuncs); taichi CPU all hardware threads; warp CPU 1 (single-threaded kernels)")
    nv = d["nvml"]
    if nv.get("available"):
        for g in nv["gpus"]:
            print(f"GPU {g['index']}: {g['name']}, {g['memory_bytes'] / 2**30:.1f} GiB, driver {nv['driver_version']}")
    else:
        print(f"GPU: none ({d['cuda']['reason']}; {nv['reason']})")
    print("versions: " + ", ".join(f"{k} {v}" for k, v in d["versions"].items() if v))
    print(f"commit: {d['commit']}")
    return 0


def _check_writable(path: str) -> None:
    """Make the results file's folder and write a scratch file there, before the run."""
    import tempfile
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise ValueError(f"results file {path!r} is a directory")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p.parent):
            pass
    except OSError as e:
        raise ValueError(f"cannot write results to {path!r}: {e.strerror or e}") from e


def _cmd_bench(args) -> int:
    from hpec import backends, bench

    if args.kernel == "network":
        from fiducial_nav.goggles import bench as net_bench

        if not (0 < args.rate <= 1000):
            raise ValueError(f"--rate must be in (0, 1000] frame pairs per second, got {args.rate}")
        outputs = [(p, fmt) for p, fmt in ((args.json, "json"), (args.csv, "csv")) if p]
        for path, _ in outputs:
            _check_writable(path)
        rows = net_bench.rows(seconds=args.seconds, rate_hz=args.rate)
        for path, fmt in outputs:
            bench.write_rows(rows, path, fmt)
        print(bench.markdown(rows), end="")
        return 0

    device = backends.normalize_device(args.device)
    extra_rows: list[dict] = []  # rows measured outside the harness (bench slam --pipeline)
    if args.backend != "all":
        chosen = [args.backend]
    elif device == "cpu":
        chosen = list(backends.BACKENDS)
    else:  # numpy has no GPU: "all" means the GPU backends, with numpy as the CPU anchor
        chosen = [b for b in backends.BACKENDS if b != "numpy"]
    if args.kernel == "ogrid":
        from hpec.ogrid import bench as ogrid_bench
        from hpec.ogrid.scenes import load_scene

        if not (args.resolution > 0 and args.resolution < float("inf")):
            raise ValueError(f"--resolution must be a positive number of metres, got {args.resolution}")
        if args.backend == "all":
            raise ValueError("bench ogrid times one backend against OctoMap: pick --backend numpy, taichi or warp")
        pts, origin = load_scene(args.scene)
        groups = [ogrid_bench.cases(pts, origin, res=args.resolution, max_range=args.max_range, backend=args.backend,
                                    device=device, workload=f"{args.scene} {pts.shape[0]} points",
                                    layout=args.layout)]
        shown = ["ms_median", "mpoints_per_s", "voxel_agreement", "memory_bytes"]
    elif args.kernel == "slam":
        from hpec.slam import bench as slam_bench

        if args.pipeline_bounds not in (None, "auto"):
            raise ValueError(f"--pipeline-bounds must be 'auto' (or left out: unbounded), got {args.pipeline_bounds!r}")
        field_backend = "numpy" if args.backend == "all" else args.backend
        all_cases = slam_bench.cases(field_backend, device, icp=not args.no_icp)
        groups = [[c for c in all_cases if c.impl.endswith("_1")], [c for c in all_cases if c.impl.endswith("_2")]]
        shown = ["ms_median", "translation_error_m", "rotation_error_deg"]
        if args.pipeline:
            extra_rows = slam_bench.pipeline_rows(args.pipeline, field_backend if field_backend != "numpy" else "taichi",
                                                  device, bounds=args.pipeline_bounds,
                                                  device_rectify=RECTIFY[args.pipeline_rectify],
                                                  device_search=SEARCH[args.pipeline_search],
                                                  device_plan=PLAN[args.pipeline_plan],
                                                  warmup=not args.pipeline_no_warmup,
                                                  stereo_ahead=AHEAD[args.pipeline_ahead],
                                                  field_radius=args.pipeline_field_radius)
    elif args.kernel == "fiducial":
        from fiducial_nav import bench as fiducial_bench

        # the pipeline (numpy + OpenCV) on the CPU with ArUco beside it, and its compiled path
        # (Warp CPU kernels) when Warp on the CPU is chosen; the detector's image kernels
        # (threshold + labelling) on each chosen backend and device
        groups = [fiducial_bench.cases(max_iterations=args.pose_iterations, compiled="warp" in chosen and device == "cpu")
                  + [c for b in chosen for c in fiducial_bench.kernel_cases(b, device)]]
        shown = ["ms_median", "frames_per_s"]
    elif args.kernel == "stereo":
        from hpec.stereo import bench as stereo_bench
        from hpec.stereo.data import SCENES, load_pair

        scenes = SCENES if args.scene == "all" else (args.scene,)
        groups = [stereo_bench.cases(load_pair(sc), backends_=chosen, device=device, num_d=args.num_disparities,
                                     method=args.method, paths=args.paths) for sc in scenes]
        shown = ["ms_median", "bad2_total", "bad2_valid", "density", "avgerr"]
    elif args.kernel == "stream":
        from hpec.kernels import stream

        groups = [stream.cases(args.op, chosen, device, args.size)]
        shown = ["ms_median", "bandwidth"]
    else:
        from hpec.kernels import peak

        groups = [peak.cases(chosen, device, args.size, args.iterations)]
        shown = ["ms_median", "throughput"]
    outputs = [(p, fmt) for p, fmt in ((args.json, "json"), (args.csv, "csv"), (args.parquet, "parquet")) if p]
    for path, _ in outputs:
        _check_writable(path)  # before the run, so its results are not lost at the end
    settings = bench.Settings(repeats=args.repeats, min_time=args.min_time, warmup=args.warmup)
    # One measurement per group: a group's cases are interleaved and compared with its anchors.
    rows = [r for cases in groups for r in bench.measure(cases, settings, progress=sys.stderr.isatty())]
    rows += extra_rows
    for path, fmt in outputs:
        bench.write_rows(rows, path, fmt)
    print(bench.markdown(rows, metrics=shown + ["first_call_time"]), end="")
    seen = set()
    for c in (c for cases in groups for c in cases):
        if c.threads is not None and (c.backend, c.device) not in seen:
            seen.add((c.backend, c.device))
            print(f"note: {c.backend} on {c.device} used {c.threads} CPU thread(s)")
    return 0


def run_guarded(prog: str, call, known=lambda: ()) -> int:
    """``call()``'s exit code; a failure becomes one line on stderr and exit code 1 (130 when
    interrupted). Errors of the types ``known()`` names (beside ValueError, TypeError and
    OSError) print their message alone; others are prefixed with their type. Shared by the
    project's command lines (hpec, fiducial-nav, goggles)."""
    try:
        return call()
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - the CLI turns every failure into one line
        kind = "" if isinstance(e, (ValueError, TypeError, OSError, *known())) else f"{type(e).__name__}: "
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"{prog}: error: {kind}{msg}", file=sys.stderr)
        return 1


def _known_errors():
    from hpec.backends import BackendError
    from hpec.bench import CheckFailed

    return BackendError, CheckFailed


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    commands = {"info": _cmd_info, "stereo": _cmd_stereo, "study": _cmd_study, "slam": _cmd_slam}
    return run_guarded("hpec", lambda: commands.get(args.command, _cmd_bench)(args), _known_errors)


if __name__ == "__main__":
    sys.exit(main())
