"""``hpec study``: the processor trade study (Tweddle 2010, chapter 4) regenerated.

1. **Measure** the navigation kernels on this machine (CPU backends by default): STREAM triad
   and the FMA peak (the empirical roofline), SGM 8 and 4 paths and BM on the EuRoC pair at
   640x480 with 128 disparities, a 640x480 frame into a dense 5 cm occupancy grid (OctoMap
   timed beside it), and a fiducial frame (ArUco beside it).
2. **Merge** rows measured elsewhere (``--merge``; by default the GPU rows committed under
   ``studies/results/``), so a GPU's measured times sit beside its predictions.
3. **Predict** every kernel on every catalogued processor from its cost model and the
   processor's roofline (:mod:`hpec.profiles.roofline`), and on every measured machine from
   its empirical roofline; report the prediction error where a time was measured.
4. **Energy per frame**: modelled (power figure x time) unless measured; every figure says
   which.
5. Write ``results/study-<timestamp>/``: ``measurements.csv``/``.parquet`` (tidy rows), the
   tables (markdown and CSV), the figures (PNG) and a ``README.md`` saying what was measured,
   what was modelled and on which machine.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from hpec import bench, system
from hpec.profiles.catalogue import Processor, load_catalogue
from hpec.profiles.roofline import Machine, predict

ROOT = Path(__file__).resolve().parents[2]
KERNELS = ("stream", "peak", "stereo", "ogrid", "fiducial")
REPEATS = 5  # rounds of the interleaved run (each case one sample a round)
# what the study predicts: workload name -> (description, frames it is "per")
WORKLOADS = {
    "stereo_sgm8": "SGM 8 paths, census 9x7, 640x480, D = 128",
    "stereo_sgm4": "SGM 4 paths, census 9x7, 640x480, D = 128",
    "stereo_bm": "SAD block matching 9x9, 640x480, D = 128",
    "ogrid_insert": "640x480 depth frame (307,200 points) into a 5 cm grid, 5.6 m range",
    "fiducial_frame": "CCC target on a running track, 640x480: detect in four marker windows + pose + MEKF (compiled)",
    "fiducial_frame_roi": "CCC target on a running track, 640x480: detect in the window around the target + pose + MEKF",
    "fiducial_frame_full": "CCC target, 640x480: detect over the whole frame (a lost track) + pose + MEKF",
}
# fiducial workloads -> the search their frame makes (fiducial_nav.cost.frame_work)
FIDUCIAL_WORKLOADS = {"fiducial_frame": "markers", "fiducial_frame_roi": "roi", "fiducial_frame_full": "full"}
# the H200 run of 2026-12-14 for its occupancy rows only (its stereo rows are of kernels since
# replaced: Taichi's per-line aggregation, 314 ms; Warp's tile layout); of the H100 runs the newest
# rows of each kernel and backend: Warp's stereo, occupancy and energy from 0e6d658 (words SGM), its
# SLAM pipeline from d16d6ca (recorded launches); Taichi's stereo (words SGM) and laser scan from
# 8484e64, its occupancy, energy and memory from 8f71eff, its pipeline from 0bf286e (compute graphs);
# the rest (Taichi's fiducial and localisation profile, Warp's fiducial and memory) from 7e3c808
_H100_OLD, _H100_NEW = "studies/results/gpu_h100_2026-12-15_7e3c808", "studies/results/gpu_h100_2026-12-21_0e6d658"
_H100_TI, _H100_TI2 = "studies/results/gpu_h100_2026-12-22_8484e64", "studies/results/gpu_h100_2026-12-22_8f71eff"
DEFAULT_MERGE = ("studies/results/gpu_h200_2026-12-14/gpu_info.json", "studies/results/gpu_h200_2026-12-14/ogrid_*.json",
                 f"{_H100_OLD}/fiducial_taichi.json", f"{_H100_OLD}/localise_profile_taichi.json",
                 f"{_H100_TI}/stereo_taichi.json", f"{_H100_TI}/ogrid_scan_taichi.json",
                 f"{_H100_TI2}/ogrid_synthetic_taichi.json", f"{_H100_TI2}/energy_taichi.json",
                 f"{_H100_TI2}/memory_taichi.json", "studies/results/gpu_h100_2026-12-22_0bf286e/slam_box_taichi.json",
                 f"{_H100_OLD}/fiducial_warp.json", f"{_H100_OLD}/memory_warp.json",
                 f"{_H100_NEW}/stereo_warp.json", f"{_H100_NEW}/ogrid_*_warp.json", f"{_H100_NEW}/energy_warp.json",
                 "studies/results/gpu_h100_2026-12-21_d16d6ca/slam_box_warp.json",
                 "studies/results/ceilings_h100.json",
                 "studies/results/gpu_stream_variants_h200.json")
# measured device names -> the catalogue entry that describes the same part
DEVICE_TO_CATALOGUE = {"NVIDIA H200": "h200", "NVIDIA H100 80GB HBM3": "h100_sxm"}


@dataclass(frozen=True)
class StudyOptions:
    kernels: tuple[str, ...] = KERNELS
    backends: tuple[str, ...] = ("taichi",)
    device: str = "cpu"
    processors: tuple[str, ...] | None = None
    quick: bool = False
    merge: tuple[str, ...] | None = None  # None: DEFAULT_MERGE
    cpu_power_w: float | None = None  # to model this CPU's energy; None: unknown

    def __post_init__(self):
        bad = [k for k in self.kernels if k not in KERNELS]
        if bad or not self.kernels:
            raise ValueError(f"kernels must be among {', '.join(KERNELS)}, got {', '.join(bad) or 'none'}")
        from hpec import backends as be

        for b in self.backends:
            be.check_backend(b)
        if self.cpu_power_w is not None and not (0 < self.cpu_power_w < float("inf")):
            raise ValueError(f"cpu power must be a positive number of watts, got {self.cpu_power_w}")


CACHE_CAVEATS = ("cachegrind's limits: two levels only (first and last level, no middle level), LRU replacement, "
                 "no hardware prefetch, write-allocate; instruction counts are this x86-64 build's, not the modelled "
                 "processor's. Per-frame figures are marginal: (run(2N) - run(N)) / N.")


# --------------------------------------------------------------------------- costs

SGM_WORKLOADS = {"stereo_sgm8": 8, "stereo_sgm4": 4}  # workload -> paths (640x480, D = 128, census 9x7)
SGM_LAYOUTS = ("line", "tile", "vec", "lanes", "shfl", "words")  # the SGM plans' aggregation layouts


def sgm_workload_cost(workload: str, layout: str = "line"):
    """Cost of an SGM workload in one aggregation layout: "line"/"tile"/"vec" add each path into S
    (how the CPU plans and Taichi run), "lanes"/"shfl"/"words" keep each path's costs apart and sum them
    once (Warp's CUDA default): 3.2 against 1.0 GB a frame at 8 paths."""
    from hpec.kernels.sgm.cost import sgm_cost, total
    from hpec.stereo import SGMParams

    return total(sgm_cost(480, 640, 128, SGMParams(paths=SGM_WORKLOADS[workload]), layout))


def bm_workload_cost(layout: str = "scalar"):
    """Cost of the BM workload (block 9, 640x480, D = 128) in one layout: "scalar" through two
    int32 volumes, "vec" (Taichi's CPU bands) with only images and outputs in DRAM."""
    from hpec.kernels.bm.cost import bm_cost
    from hpec.kernels.sgm.cost import total
    from hpec.stereo import BMParams

    return total(bm_cost(480, 640, 128, BMParams(block_size=9), layout))


def sgm_layout(r) -> str | None:
    """The aggregation layout an SGM row ran: its params' ``layout`` (the plan's, recorded by the
    stereo cases) or an explicitly asked ``aggregation``; None where only "auto" was recorded."""
    params = _params(r)
    for k in ("layout", "aggregation"):
        if params.get(k) in SGM_LAYOUTS:
            return params[k]
    return None


def record_layout(params: dict, plan) -> None:
    """Write the layout a stereo plan resolved (its ``aggregation``: "auto" picks one per device)
    into a case's ``params``, which become the row's: prepare calls it, before rows are made."""
    layout = getattr(plan, "aggregation", None) or getattr(plan, "layout", None)  # SGM's, BM's
    if layout is not None:
        params["layout"] = layout


def _row_cost(r, workload: str, costs):
    """(cost, cost model) of a measured row's workload: an SGM or BM row is modelled in the layout
    it ran (SGM: the line model where the layout was not recorded, and the row says so)."""
    if workload in SGM_WORKLOADS:
        layout = sgm_layout(r)
        if layout in ("lanes", "shfl", "words"):
            return sgm_workload_cost(workload, "lanes"), "lanes"
        if layout == "vec":
            return sgm_workload_cost(workload, "vec"), "vec"
        return costs.get(workload), "line" if layout else "line (layout not recorded)"
    if workload == "stereo_bm" and _params(r).get("layout") == "vec":
        return bm_workload_cost("vec"), "vec"
    return costs.get(workload), ""


def workload_costs() -> dict:
    """Cost (ops by type, minimum bytes) of each predicted workload, from the kernels' models
    (a new dict each call, its values computed once a process)."""
    return dict(_workload_costs())


@functools.lru_cache(maxsize=1)
def _workload_costs() -> dict:
    from hpec.kernels.raycast.cost import insertion_cost, ray_steps
    from hpec.ogrid import OccupancyGrid
    from hpec.ogrid.bench import scan_bounds
    from hpec.ogrid.scenes import synthetic_room

    out = {w: sgm_workload_cost(w) for w in SGM_WORKLOADS}
    out["stereo_bm"] = bm_workload_cost()
    pts, o = synthetic_room()
    res, rng = 0.05, 5.6
    d = np.linalg.norm(pts - o, axis=1, keepdims=True)
    clipped = o + (pts - o) * np.minimum(1.0, rng / d)
    lo_hi = scan_bounds(pts, o, res, rng)
    klo = np.floor(np.asarray(lo_hi[0]) / res).astype(np.int64)
    shape = np.floor(np.asarray(lo_hi[1]) / res).astype(np.int64) - klo + 1
    box = int(np.prod(shape))
    # the voxels the frame updates, from the Taichi map (the numpy reference's voxel set, which
    # the backend agreement tests hold it to, in 0.7 s instead of ~15)
    g = OccupancyGrid(res, bounds=lo_hi, backend="taichi")
    g.insert_point_cloud(pts, o, max_range=rng)
    centres, _ = g.known_voxels()
    flat = np.ravel_multi_index(tuple((np.floor(centres / res).astype(np.int64) - klo).T), tuple(shape))
    swept = 256 * np.unique(flat // 256).size  # the voxels of the blocks _apply sweeps
    out["ogrid_insert"] = insertion_cost(pts.shape[0], ray_steps(clipped, o, res), box, int(flat.size), swept)
    from fiducial_nav import cost as fc

    for w, search in FIDUCIAL_WORKLOADS.items():
        out[w] = fc.total(fc.frame_cost(fc.bench_frame_work(search)))
    return out


# --------------------------------------------------------------------------- measure

def _euroc_pair():
    from hpec.stereo.data import euroc_640x480

    return euroc_640x480()


def _stereo_cases(backend: str, device: str):
    from hpec import backends as be
    from hpec.kernels._bench import versions_for
    from hpec.stereo import BMParams, SGMParams, make_plan

    rt = be.get_runtime(backend, device)
    left, right = _euroc_pair()
    out = []
    for impl, method, params in (("hpec_sgm8", "sgm", SGMParams(paths=8)), ("hpec_sgm4", "sgm", SGMParams(paths=4)),
                                 ("hpec_bm", "bm", BMParams(block_size=9))):
        case_params = {"method": method, "num_disparities": 128, **rt.notes}

        def prepare(method=method, params=params, case_params=case_params):
            plan = make_plan(method, left.shape, 0, 128, params, backend=backend, device=device)
            plan.upload(left, right)
            record_layout(case_params, plan)
            return plan

        out.append(bench.Case(kernel="stereo", impl=impl, backend=backend, device=rt.device, device_name=rt.device_name,
                              workload="euroc 640x480 D=128", prepare=prepare, run=lambda p: p.run(), sync=rt.synchronize,
                              fetch=lambda p: p.fetch(), threads=rt.threads, versions=versions_for(backend),
                              init_s=rt.init_s, label=impl, params=case_params))
    return out


def measure(opts: StudyOptions, progress=None) -> list[dict]:
    """Rows measured here, one group per kernel (see the module docstring)."""
    from hpec.kernels import peak, stream

    settings = bench.Settings(repeats=1 if opts.quick else REPEATS, min_time=0.0 if opts.quick else 0.5,
                              warmup=0 if opts.quick else 1)
    groups = []
    for k in opts.kernels:
        if k == "stream":
            n = 1 << 22 if opts.quick else None
            groups.append(("stream", lambda n=n: stream.cases("triad", list(opts.backends), opts.device, n)))
        elif k == "peak":
            n, it = (1 << 16, 256) if opts.quick else (None, None)
            groups.append(("peak", lambda n=n, it=it: peak.cases(list(opts.backends), opts.device, n, it)))
        elif k == "stereo":
            for b in opts.backends:
                groups.append((f"stereo {b}", lambda b=b: _stereo_cases(b, opts.device)))
        elif k == "ogrid":
            from hpec.ogrid import bench as ob
            from hpec.ogrid.scenes import synthetic_room

            for b in opts.backends:
                def og(b=b):
                    pts, o = synthetic_room()
                    return ob.cases(pts, o, res=0.05, max_range=5.6, backend=b, device=opts.device,
                                    workload=f"synthetic {pts.shape[0]} points", layout="dense")
                groups.append((f"ogrid {b}", og))
        elif k == "fiducial" and opts.device == "cpu":
            from fiducial_nav import bench as fb

            groups.append(("fiducial", lambda: fb.cases(compiled=True)))
    # every group's cases timed in one interleaved run (A B C ... A B C ...), so that the ceilings
    # (stream, peak) and the kernels they bound see the same machine: this VM's speed swings 2-3x
    # within minutes, and ceilings measured minutes away from the kernels gave measured/predicted
    # ratios that moved 2x between study runs
    cases = []
    for i, (name, make) in enumerate(groups):
        if progress:
            progress(i, len(groups) + 1, f"cases of {name}")
        cases += [dataclasses.replace(c, group=name) for c in make()]
    if progress:
        progress(len(groups), len(groups) + 1, f"preparing and timing {len(cases)} cases interleaved")
    rows = bench.measure(cases, settings)
    if progress:
        progress(len(groups) + 1, len(groups) + 1, "done")
    return rows


# studies/gpu_session.sh's outputs that are profiles, not benchmark rows (gpu_memory.py,
# gpu_localise_profile.py, slam_plan_profile.py): a results folder's *.json glob passes over them
NOT_ROWS = ("memory_", "localise_profile_", "plan_profile_", "insert_kernels_")


def _file_host(f: Path) -> dict | None:
    """The host a results file was measured on, from the machine description written beside it
    (``<stem>_info.json``, or the folder's ``gpu_info.json``), or None where there is none."""
    for info in (f.with_name(f.stem + "_info.json"), f.with_name("gpu_info.json")):
        if info.is_file():
            try:
                d = json.loads(info.read_text())
            except (OSError, ValueError) as e:
                raise ValueError(f"--merge {f}: its machine description {info.name} cannot be read ({e})") from None
            host = d.get("host") if isinstance(d, dict) else None
            if isinstance(host, dict):
                gpus = (d.get("cuda") or {}).get("devices") or []
                return {**host, "gpus": gpus}
    return None


def other_host_cpu(host: dict | None) -> str | None:
    """The name a merged file's CPU rows get when its host is not this machine: CPU model names
    repeat between machines (the GPU machines' CPUs and this VM's are both "Intel(R) Xeon(R)
    Processor", and both hosts are called "vm"), so a CPU measured elsewhere is told apart by its
    thread count and the GPU it sits beside; None where the host is this machine's kind or unknown."""
    if not host or not host.get("cpu_model"):
        return None
    if host.get("cpu_model") == system.cpu_model() and host.get("cpu_threads") == system.cpu_threads():
        return None
    where = f", host of {host['gpus'][0]}" if host.get("gpus") else ""
    return f"{host['cpu_model']} ({host.get('cpu_threads')} threads{where})"


def merged_rows(patterns) -> list[dict]:
    """Rows of the results files the patterns match; CPU rows measured on another machine are
    renamed by :func:`other_host_cpu`, so they are not taken for this machine's."""
    rows = []
    for pat in patterns:
        p = Path(pat)
        files = sorted(ROOT.glob(pat)) if not p.is_absolute() and not p.exists() else sorted(p.parent.glob(p.name))
        if not files:
            raise ValueError(f"--merge {pat}: no such results file")
        for f in files:
            if f.name.endswith(("_info.json", "_kernels.json")) or f.name == "gpu_info.json" \
                    or f.name.startswith(NOT_ROWS):
                continue  # machine descriptions, per-kernel breakdowns and profiles, not rows
            got = bench.read_rows(f)
            if not isinstance(got, list) or not all(isinstance(r, dict) and {"kernel", "metric", "value"} <= r.keys()
                                                    for r in got):
                raise ValueError(f"--merge {f}: not benchmark rows (a list of objects with kernel, metric and value)")
            cpu = other_host_cpu(_file_host(f))
            if cpu is not None:
                got = [{**r, "device_name": cpu} if r.get("device") == "cpu" else r for r in got]
            rows += got
    return rows


# --------------------------------------------------------------------------- machines

def _best(rows, device_name, kernel, metric, threads=None, backend=None, layout=None):
    """The largest value of a ceiling's rows on a device, of one thread count, backend and
    layout (the params' ``layout``) where given."""
    v = [r["value"] for r in rows if r["device_name"] == device_name and r["kernel"] == kernel and r["metric"] == metric
         and (threads is None or r.get("threads") == threads) and (backend is None or r.get("backend") == backend)
         and (layout is None or _params(r).get("layout") == layout)]
    return max(v) if v else None


def _threads(r) -> int | None:
    """A row's thread count, None where it has none (GPU rows; NaN from a CSV)."""
    t = r.get("threads")
    return int(t) if isinstance(t, (int, float)) and t == t else None


def thread_machines(rows, machines: dict[str, Machine]) -> dict[tuple[str, int], Machine]:
    """A measured CPU's roofline at each thread count its rows ran with, where both ceilings were
    measured with exactly that many threads (numpy and Warp CPU run one thread, so their kernels
    are set against the one-thread FMA peak and triad, not the whole machine's):
    ``(device name, threads) -> Machine``; and, keyed ``(device name, threads, backend,
    "scalar")``, the same with the backend's one-lane FMA ceiling (the peak kernel's scalar
    layout), the matching peak of the kernels :func:`_one_lane` names."""
    out = {}
    keys = {(r.get("device_name"), _threads(r)) for r in rows if r.get("device") == "cpu"}
    for dev, t in sorted(k for k in keys if k[0] in machines and k[1] is not None):
        F, B = _best(rows, dev, "peak_fma", "throughput", t), _best(rows, dev, "stream_triad", "bandwidth", t)
        if F is not None and B is not None:
            m, th = machines[dev], f"{t} thread{'s' if t > 1 else ''}"
            out[dev, t] = Machine(f"{dev}, {th}", F, m.int32_gops, B, m.power_w,
                                  f"FP32 peak and bandwidth: measured with {th}; " + m.basis.split("; ")[-1]
                                  + "; int16 SIMD lanes: twice the int32 rate", m.int_assumed, int16_lanes=2.0)
            # the one-lane ceilings (peak kernel's scalar layout) of each backend that measured one
            for be in sorted({r.get("backend") for r in rows if r.get("device_name") == dev}):
                F1 = _best(rows, dev, "peak_fma", "throughput", t, backend=be, layout="scalar")
                if F1 is not None:
                    out[dev, t, be, "scalar"] = Machine(
                        f"{dev}, {th}, one lane a thread", F1, m.int32_gops, B, m.power_w,
                        f"FP32 peak: {be}'s one-lane (scalar) FMA kernel, measured with {th}; bandwidth: measured "
                        f"with {th}; " + m.basis.split("; ")[-1], m.int_assumed)
    return out


# CPU code that runs one lane a thread (no SIMD): the occupancy insertion's walk (a ray a thread,
# data-dependent branches and trip counts, on every backend) and the stereo plans outside their
# "vec" layouts; set against the one-lane ceiling where its backend measured one
def _one_lane(r, workload: str) -> bool:
    if r.get("device") != "cpu" or r.get("backend") == "numpy":  # numpy's ufuncs are SIMD loops
        return False
    if workload == "ogrid_insert":
        return True
    if workload in SGM_WORKLOADS or workload == "stereo_bm":
        return _params(r).get("layout") not in ("vec", None)
    return False


def measured_machines(rows, catalogue: dict[str, Processor], cpu_power_w=None) -> dict[str, Machine]:
    """An empirical roofline per measured device: the best FMA-peak throughput and STREAM triad
    bandwidth measured on it; the catalogue's datasheet figure where a ceiling was not measured
    there (the basis says which)."""
    out = {}
    for dev in sorted({r["device_name"] for r in rows if r["kernel"] in ("stereo", "ogrid_insert", "fiducial")}):
        F = _best(rows, dev, "peak_fma", "throughput")
        B = _best(rows, dev, "stream_triad", "bandwidth")
        cat = catalogue.get(DEVICE_TO_CATALOGUE.get(dev, ""))
        basis = []
        if F is None and cat is not None:
            F = cat.value("peak_fp32")
            basis.append("FP32 peak: datasheet")
        elif F is not None:
            basis.append("FP32 peak: measured")
        if B is None and cat is not None:
            B = cat.value("memory_bandwidth")
            basis.append("bandwidth: datasheet")
        elif B is not None:
            basis.append("bandwidth: measured")
        I = cat.value("peak_int32") if cat is not None else None
        basis.append("int32 peak: " + (cat.basis("peak_int32") if I is not None else "FP32/2 assumed"))
        power = cat.value("tdp") if cat is not None else cpu_power_w
        out[dev] = Machine(dev, F, I, B, power, "; ".join(basis), I is None)
    return out


def catalogue_machine(p: Processor) -> Machine:
    return Machine(p.name, p.value("peak_fp32"), p.value("peak_int32"), p.value("memory_bandwidth"), p.value("tdp"),
                   "catalogue", p.value("peak_int32") is None)


# --------------------------------------------------------------------------- tables

def _params(r) -> dict:
    p = r.get("params")
    return p if isinstance(p, dict) else json.loads(p or "{}")


def _measured_workload(r, metric: str = "ms_median") -> str | None:
    if r["metric"] != metric:
        return None
    if r["kernel"] == "stereo" and r["workload"] == "euroc 640x480 D=128":
        return {"hpec_sgm8": "stereo_sgm8", "hpec_sgm4": "stereo_sgm4", "hpec_bm": "stereo_bm"}.get(r["impl"])
    if r["kernel"] == "ogrid_insert" and str(r["workload"]).startswith("synthetic"):
        params = _params(r)
        if metric == "energy_per_frame" and not params:  # studies/gpu_energy.py before it wrote params: 5 cm, 5.6 m
            params = {"resolution": 0.05, "max_range": 5.6}
        if params.get("max_range") == 5.6 and params.get("resolution") == 0.05:
            if r["impl"] == "hpec_dense_resident" or (r["impl"] == "hpec_dense" and r["device"] == "cpu"):
                return "ogrid_insert"
    if r["kernel"] == "fiducial" and r["impl"] == "frame":
        return "fiducial_frame" if r["backend"] == "warp" else "fiducial_frame_roi"
    if r["kernel"] == "fiducial" and r["impl"] == "frame_full_search":
        return "fiducial_frame_full"
    return None


def processor_table(cat: list[Processor]) -> list[dict]:
    """The thesis' Table 4.2, extended: peak, power and performance per watt, with bases."""
    out = []
    for p in cat:
        F, W = p.value("peak_fp32"), p.value("tdp")
        out.append({"processor": p.name, "key": p.key, "class": p.cls, "group": p.group, "year": p.year,
                    "peak_fp32_gflops": F, "peak_basis": p.basis("peak_fp32"), "power_w": W,
                    "power_basis": p.basis("tdp"), "gflops_per_w": F / W if F and W else None,
                    "bandwidth_gbs": p.value("memory_bandwidth"), "bandwidth_basis": p.basis("memory_bandwidth"),
                    "radiation": p.radiation.get("tolerance", "")})
    return out


def prediction_table(costs, machines: dict[str, Machine], kind: str, sgm_layouts: dict[str, str] | None = None) -> list[dict]:
    """Every workload predicted on every machine. ``sgm_layouts`` (machine key -> "lanes" or
    "line") picks the SGM cost model per machine: the layout this project runs there (GPUs
    lanes, the rest line); machines not named get the line model."""
    out = []
    sgm_layouts = sgm_layouts or {}
    for w, c0 in costs.items():
        for key, m in machines.items():
            model = sgm_layouts.get(key, "line") if w in SGM_WORKLOADS else ""
            c = sgm_workload_cost(w, model) if model == "lanes" else c0
            pr = predict(c, m)
            ms = pr.seconds * 1e3 if pr.seconds is not None else None
            fps = 1e3 / ms if ms else None
            energy = m.power_w * pr.seconds * 1e3 if (m.power_w and pr.seconds) else None
            out.append({"workload": w, "machine": m.name, "key": key, "kind": kind, "predicted_ms": ms,
                        "predicted_fps": fps, "bound": pr.bound, "cost_model": model, "int_peak_assumed": pr.int_assumed,
                        "energy_mj_per_frame": energy, "energy_basis": "modelled (power x predicted time)" if energy else "",
                        "fps_per_w": fps / m.power_w if (fps and m.power_w) else None,
                        "ops": c.operations, "bytes_min": c.bytes_min})
    for w in costs:
        ranked = sorted((r for r in out if r["workload"] == w and r["fps_per_w"]), key=lambda r: -r["fps_per_w"])
        for i, r in enumerate(ranked, 1):
            r["rank_fps_per_w"] = i
    return out


def comparison_table(rows, costs, machines: dict[str, Machine], by_threads: dict | None = None) -> list[dict]:
    """Measured against predicted on every measured machine (empirical roofline); a CPU row is
    set against the ceilings measured with its own thread count where ``by_threads``
    (:func:`thread_machines`) has them, and one-lane code (:func:`_one_lane`) against its
    backend's one-lane FMA ceiling where that was measured (the roofline_basis column says so)."""
    out = []
    by_threads = by_threads or {}
    for r in rows:
        w = _measured_workload(r)
        if w is None or r["device_name"] not in machines:
            continue
        key = (r["device_name"], _threads(r))
        m = (by_threads.get((*key, r["backend"], "scalar")) if _one_lane(r, w) else None) \
            or by_threads.get(key) or machines[r["device_name"]]
        cost, model = _row_cost(r, w, costs)
        pr = predict(cost, m) if cost is not None else None
        ms_pred = pr.seconds * 1e3 if pr is not None and pr.seconds is not None else None
        measured = r["value"]
        energy = m.power_w * measured if m.power_w else None
        out.append({"workload": w, "machine": r["device_name"], "backend": r["backend"], "impl": r["impl"],
                    "threads": r.get("threads"),
                    "measured_ms": measured, "predicted_ms": ms_pred,
                    "error_pct": 100 * (ms_pred - measured) / measured if ms_pred else None,
                    "measured_over_predicted": measured / ms_pred if ms_pred else None,
                    "bound": pr.bound if pr else "no cost model", "cost_model": model, "roofline_basis": m.basis,
                    "ops": cost.operations if cost else None,
                    "bytes_min": cost.bytes_min if cost else None,
                    "energy_mj_per_frame": energy,
                    "energy_basis": "modelled (power figure x measured time)" if energy else "unknown (no power figure)",
                    "repeats": r["repeats"], "commit": r["commit"]})
    calibrate(out)
    return out


def fiducial_note() -> str:
    """What the fiducial rows' predictions mean (the study README's line)."""
    from fiducial_nav import cost as fc

    share = fc.narrow_share(fc.frame_cost(fc.bench_frame_work("markers")))
    return (f"{100 * share:.0f} % of the compiled tracked frame's operations run at most four threads wide (labelling, "
            "candidates and moments a thread a marker; pose and filter one thread, float64, counted at the FP32 "
            "peak). The roofline spreads them over the whole chip, so its fiducial predictions for GPUs and "
            "many-core CPUs are far below what this code reaches (the catalogue has no per-core figures to bound "
            "them); on a measured CPU a one-thread row is set against the one-thread ceilings.")


NVML_BASIS = "measured (NVML total energy)"


def energy_table(rows, machines: dict[str, Machine]) -> list[dict]:
    """Energy per frame measured by NVML's total-energy counter (``studies/gpu_energy.py``: delta
    mJ over a run of seconds / frames) beside the model the other tables use (the power figure
    x the same run's mean frame time), with the device's idle power from the same file (one run a
    backend, each with its own idle measurement: the card's idle draw moves between runs)."""
    idle = {(r["device_name"], r["backend"], r["commit"]): r["value"] for r in rows if r["metric"] == "idle_power"}
    by = {}
    for r in rows:
        if r.get("basis") == NVML_BASIS:
            by.setdefault((r["device_name"], r["backend"], r["kernel"], r["impl"], r["workload"], r["commit"]), {})[
                r["metric"]] = r
    out = []
    for (dev, backend, kernel, impl, workload, commit), m in sorted(by.items()):
        e, ms, w = (m[k]["value"] if k in m else None for k in ("energy_per_frame", "ms_mean", "average_power"))
        if e is None:
            continue
        wl = _measured_workload(m["energy_per_frame"], "energy_per_frame") or f"{kernel} {impl}"
        power = machines[dev].power_w if dev in machines else None
        modelled = power * ms if power and ms else None
        out.append({"workload": wl, "machine": dev, "backend": backend, "impl": impl,
                    "energy_mj_per_frame": e, "energy_basis": NVML_BASIS, "average_power_w": w, "ms_mean": ms,
                    "frames": m["frames"]["value"] if "frames" in m else None,
                    "idle_power_w": idle.get((dev, backend, commit)), "modelled_mj_per_frame": modelled,
                    "modelled_basis": "power figure x measured time" if modelled else "unknown (no power figure)",
                    "modelled_over_measured": modelled / e if modelled else None, "commit": commit})
    return out


def use_measured_energy(comp: list[dict], energy: list[dict]) -> None:
    """Puts NVML's energy into the comparison rows measured by the same case at the same commit
    on the same machine and backend (the model's figure otherwise stays, labelled modelled)."""
    key = lambda r: (r["machine"], r["backend"], r["workload"], r["impl"], r["commit"])  # noqa: E731
    got = {key(e): e["energy_mj_per_frame"] for e in energy}
    for r in comp:
        if key(r) in got:
            r["energy_mj_per_frame"], r["energy_basis"] = got[key(r)], NVML_BASIS


def calibrate(comp: list[dict]) -> None:
    """Adds ``calibrated_ms`` and ``calibrated_error_pct`` to each row of :func:`comparison_table`:
    the roofline prediction times the implementation's efficiency on that machine, taken as the
    median measured/predicted ratio of the *other* workloads with the same machine and backend
    (leave one out, so the row's own measurement is not used). Needs at least two others;
    otherwise blank. The roofline alone bounds time from below; this asks whether one
    implementation's distance from its ceilings carries over from kernel to kernel."""
    import statistics

    for r in comp:
        others = [o["measured_over_predicted"] for o in comp
                  if o is not r and o["machine"] == r["machine"] and o["backend"] == r["backend"]
                  and o["workload"] != r["workload"] and o["measured_over_predicted"]]
        if r["predicted_ms"] and len(others) >= 2:
            r["calibrated_ms"] = r["predicted_ms"] * statistics.median(others)
            r["calibrated_error_pct"] = 100 * (r["calibrated_ms"] - r["measured_ms"]) / r["measured_ms"]
        else:
            r["calibrated_ms"] = r["calibrated_error_pct"] = None


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def markdown(rows: list[dict], cols: list[str]) -> str:
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- figures

def _figures(out: Path, ptab, pred, comp, machines) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    # roofline per measured machine, the measured kernels placed at their intensity
    for dev, m in machines.items():
        if not (m.fp32_gflops and m.bandwidth_gbs):
            continue
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        ai = np.logspace(-3, 3, 200)
        ax.loglog(ai, np.minimum(m.fp32_gflops, ai * m.bandwidth_gbs), "k-", label=f"FP32 roofline ({m.basis})")
        ax.loglog(ai, np.minimum(m.int_rate, ai * m.bandwidth_gbs), "k--",
                  label="int32 ceiling" + (" (FP32/2, assumed)" if m.int_assumed else ""))
        for r in comp:
            if r["machine"] != dev or not r["ops"]:
                continue
            ops = r["ops"]
            x = ops / r["bytes_min"]
            ax.loglog([x], [ops / (r["measured_ms"] * 1e-3) / 1e9], "o", label=f"{r['workload']} {r['backend']}")
        ax.set_xlabel("operations per DRAM byte (minimum traffic)")
        ax.set_ylabel("G operations / s")
        ax.set_title(f"{dev}: measured kernels against the roofline", fontsize=9)
        ax.legend(fontsize=6)
        fig.tight_layout()
        name = "roofline_" + "".join(ch if ch.isalnum() else "_" for ch in dev).strip("_")[:60] + ".png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        written.append(name)
    # fps per watt by processor, SGM 8 paths
    rows = sorted((r for r in pred if r["workload"] == "stereo_sgm8" and r["fps_per_w"]), key=lambda r: r["fps_per_w"])
    if rows:
        cls = {p["processor"]: p["class"] for p in ptab}
        colours = {"CPU": "tab:blue", "GPU": "tab:green", "SoC": "tab:orange", "FPGA": "tab:red", "DSP": "tab:purple"}
        fig, ax = plt.subplots(figsize=(7, 0.28 * len(rows) + 1.2))
        ax.barh([r["machine"][:40] for r in rows], [r["fps_per_w"] for r in rows],
                color=[colours.get(cls.get(r["machine"]), "grey") for r in rows])
        ax.set_xscale("log")
        ax.set_xlabel("predicted frames/s per W (SGM 8 paths, 640x480, D = 128; roofline bound, TDP)")
        ax.tick_params(axis="y", labelsize=6)
        fig.tight_layout()
        fig.savefig(out / "fps_per_watt_sgm8.png", dpi=110)
        plt.close(fig)
        written.append("fps_per_watt_sgm8.png")
    # 2009 against today: GFLOP/s per W by year and group
    pts = [p for p in ptab if p["gflops_per_w"]]
    if pts:
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        for g in sorted({p["group"] for p in pts}):
            sel = [p for p in pts if p["group"] == g]
            ax.semilogy([p["year"] for p in sel], [p["gflops_per_w"] for p in sel], "o", label=g)
            for p in sel:
                ax.annotate(p["key"], (p["year"], p["gflops_per_w"]), fontsize=5)
        ax.set_xlabel("year")
        ax.set_ylabel("peak FP32 GFLOP/s per W (TDP)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "gflops_per_watt_by_year.png", dpi=110)
        plt.close(fig)
        written.append("gflops_per_watt_by_year.png")
    return written


# --------------------------------------------------------------------------- run

def run(opts: StudyOptions, out_root="results", progress=None) -> tuple[Path, str]:
    """Run the study; returns (output folder, headline table as markdown)."""
    t0 = time.perf_counter()
    cat = load_catalogue(opts.processors)
    catalogue_all = {p.key: p for p in load_catalogue()}
    merge = DEFAULT_MERGE if opts.merge is None else opts.merge
    merged = merged_rows(merge) if merge else []  # before measuring: a bad file fails at once
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = Path(out_root) / f"study-{stamp}"
    out.mkdir(parents=True, exist_ok=False)  # before measuring: an unwritable folder fails at once
    measured = measure(opts, progress)
    rows = measured + merged
    bench.write_rows(rows, out / "measurements.csv")
    bench.write_rows(rows, out / "measurements.parquet")
    costs = workload_costs()
    ptab = processor_table(cat)
    pred = prediction_table(costs, {p.key: catalogue_machine(p) for p in cat}, "catalogue",
                            {p.key: "lanes" if p.cls == "GPU" else "line" for p in cat})
    machines = measured_machines(rows, catalogue_all, opts.cpu_power_w)
    comp = comparison_table(rows, costs, machines, thread_machines(rows, machines))
    energy = energy_table(rows, machines)
    use_measured_energy(comp, energy)
    tables = {
        "processors": (ptab, ["processor", "class", "group", "year", "peak_fp32_gflops", "peak_basis", "power_w",
                              "power_basis", "gflops_per_w", "bandwidth_gbs", "bandwidth_basis", "radiation"]),
        "predictions": (pred, ["workload", "machine", "predicted_ms", "predicted_fps", "bound", "cost_model", "int_peak_assumed",
                               "energy_mj_per_frame", "fps_per_w", "rank_fps_per_w"]),
        "measured_vs_predicted": (comp, ["workload", "machine", "backend", "threads", "measured_ms", "predicted_ms", "error_pct",
                                         "measured_over_predicted", "calibrated_ms", "calibrated_error_pct", "bound", "cost_model", "roofline_basis", "energy_mj_per_frame",
                                         "energy_basis", "repeats", "commit"]),
        "energy": (energy, ["workload", "machine", "backend", "impl", "energy_mj_per_frame", "energy_basis",
                            "average_power_w", "idle_power_w", "ms_mean", "frames", "modelled_mj_per_frame",
                            "modelled_basis", "modelled_over_measured", "commit"]),
    }
    import pandas as pd

    for name, (tab, cols) in tables.items():
        (out / f"{name}.md").write_text(markdown(tab, cols))
        pd.DataFrame(tab).to_csv(out / f"{name}.csv", index=False)
    figs = _figures(out, ptab, pred, comp, machines)
    cache_rows = []
    for f in sorted((ROOT / "studies" / "results").glob("cache_*.json")):
        cache_rows += json.loads(f.read_text())
    cache_cols = ["kernel", "geometry", "cache_D1", "cache_LL", "instructions_per_frame", "d1_miss_rate_pct",
                  "ll_miss_rate_pct", "ll_miss_bytes_per_frame", "model_ops_per_frame", "instructions_over_model_ops",
                  "commit"]
    if cache_rows:
        (out / "cache.md").write_text(CACHE_CAVEATS + "\n" + markdown(cache_rows, cache_cols))
        pd.DataFrame(cache_rows).to_csv(out / "cache.csv", index=False)
    head = sorted((r for r in pred if r["workload"] == "stereo_sgm8"), key=lambda r: r.get("rank_fps_per_w") or 999)
    headline = markdown(head, ["machine", "predicted_ms", "predicted_fps", "bound", "cost_model", "energy_mj_per_frame",
                               "fps_per_w", "rank_fps_per_w"])
    comp_md = markdown(comp, tables["measured_vs_predicted"][1][:12])
    info = system.describe()
    readme = [f"# Trade study {stamp}", "",
              f"`hpec study` at commit {system.commit()} on {info['host'].get('cpu_model')} "
              f"({info['host'].get('cpu_threads')} threads), {time.perf_counter() - t0:.0f} s.", "",
              "## Measured", "",
              f"Here ({opts.device}, backends {', '.join(opts.backends)}): kernels {', '.join(opts.kernels)}; "
              f"{len(measured)} rows. Repeats per case: {1 if opts.quick else REPEATS}"
              f"{' (--quick)' if opts.quick else ''}, median, every kernel's cases interleaved in one run (ceilings "
              "sampled beside the kernels they bound). Taichi CPU uses every hardware thread, Warp CPU and numpy one.",
              f"Merged from elsewhere: {', '.join(merge) if merge else 'nothing'} ({len(merged)} rows); their machines "
              "and commits are in the rows.", "",
              "## Modelled", "",
              "- Predicted times: the roofline of each machine (`hpec/profiles/roofline.py`) applied to each kernel's "
              "cost model; catalogued processors use their catalogue figures (basis per figure in processors.md), "
              "measured machines their measured ceilings (roofline_basis column). On a measured CPU, code that runs "
              "one lane a thread (the occupancy insertion's walk: a ray a thread, data-dependent branches; stereo "
              "outside its vec layout) is set against its backend's one-lane FMA ceiling (the peak kernel's scalar "
              "layout), SIMD code against the vector one; catalogued CPUs have only their SIMD peak, so their "
              "occupancy predictions are optimistic by up to their SIMD width.",
              "- SGM's cost model follows the aggregation layout (cost_model column): \"line\" adds each path "
              "into the summed costs in turn (CPU plans, Taichi; 3.2 GB a frame at 8 paths), \"lanes\" keeps each "
              "path's costs apart and sums them once (Warp on CUDA; 1.0 GB). Catalogued GPUs are predicted in the "
              "lanes layout, the other processors in the line layout; a measured row is modelled in the layout it "
              "ran (recorded in its params; \"line (layout not recorded)\" where a row predates that). Taichi's CPU "
              "\"vec\" layout walks the line on int16 lanes (16-disparity vectors), counted as int16 operations at "
              "twice a measured SIMD CPU's int32 rate (a SIMD register holds twice as many int16 lanes).",
              "- Fiducial workloads (`fiducial_nav/cost.py`, counts measured on the benchmark frame): "
              + fiducial_note(),
              "- Calibrated times (measured_vs_predicted): the roofline prediction times the same backend's median "
              "measured/predicted ratio on that machine over the other workloads (leave one out): a test of whether an "
              "implementation's efficiency transfers between kernels, the way predictions for unmeasured processors "
              "would use it.",
              "- Energy per frame: modelled (power figure x time, labelled so in every table) except where "
              + (f"NVML measured it ({len(energy)} GPU rows in energy.md, merged from studies/gpu_energy.py runs: delta "
                 "of the total-energy counter over runs of seconds / frames, idle power beside, not subtracted; the "
                 "model's figure beside each for comparison)" if energy else "NVML measured it (none merged in this run)")
              + ". This VM has no RAPL (no /sys/class/powercap). NVML's energy counter on "
              "H100-class parts is updated from sampled power (Yang et al., SC24): hence runs of seconds.",
              "- Cache behaviour (cache.md, when studies/results/cache_*.json exist): cachegrind, run by "
              "`python studies/cache_profile.py` (about 10 minutes, so not part of this run); its rows carry their "
              "commit. " + CACHE_CAVEATS, "",
              "## Measured against predicted", "", comp_md, "",
              "## Headline: SGM 8 paths on every catalogued processor (ranked by predicted frames/s per W)", "", headline,
              "## Files", "", "measurements.csv / .parquet; " + ", ".join(f"{n}.md/.csv" for n in tables) + "; "
              + ", ".join(figs)]
    (out / "README.md").write_text("\n".join(readme) + "\n")
    return out, headline + "\n" + comp_md
