"""`hpec bench slam` (localisation part): the 3DMatch frames 000001 and 000002 localised against
the map of frame 000000, by the project (distance field of the 2 cm occupancy grid, robust LM
on SE(3)) and by Open3D point-to-plane ICP (the peer) on the same points from the same initial
guess (frame 000000's pose), timed interleaved and scored against the ground-truth poses."""

from __future__ import annotations

import numpy as np

from hpec import backends, system
from hpec.bench import Case, Work

RES, STRIDE, MAX_RANGE = 0.02, 8, 5.0


def frames():
    import cv2

    from hpec.stereo.data import data_dir

    d = data_dir() / "rgbd_3dmatch"
    K = np.loadtxt(d / "camera-intrinsics.txt")
    out = {}
    for i in (0, 1, 2):
        dep = cv2.imread(str(d / "seq-01" / f"frame-{i:06d}.depth.png"), cv2.IMREAD_UNCHANGED)
        if dep is None:
            raise FileNotFoundError(f"3DMatch frame {i} not found under {d} (set HPEC_DATA)")
        out[i] = (dep, np.loadtxt(d / "seq-01" / f"frame-{i:06d}.pose.txt"))
    return K, out


def pose_errors(T, Tg):
    from fiducial_nav.so3 import log_so3

    return float(np.linalg.norm(T[:3, 3] - Tg[:3, 3])), float(np.degrees(np.linalg.norm(log_so3(T[:3, :3].T @ Tg[:3, :3]))))


def cases(backend: str = "numpy", device: str = "cpu", icp: bool = True) -> list[Case]:
    """Open3D ICP (anchor; left out when ``icp`` is false, for a machine without Open3D) and the
    project's localiser on ``backend`` (EDT and normal equations)."""
    if icp:
        import open3d as o3d

    from hpec.kernels.register import search_on_device_default
    from hpec.ogrid import OccupancyGrid, points_from_depth
    from hpec.slam.localise import DistanceField, register

    K, fr = frames()
    d0, T0 = fr[0]
    grid = OccupancyGrid(RES)
    grid.insert_depth_image(d0, K, T0, max_range=MAX_RANGE)
    field = DistanceField.from_points(grid.occupied_voxels(), RES, backend=backend, device=device)
    if icp:
        p0, _ = points_from_depth(d0, K, T0, stride=2)
        p0 = p0[np.linalg.norm(p0 - T0[:3, 3], axis=1) < MAX_RANGE]
        tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p0)).voxel_down_sample(0.01)
        tgt.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.05, max_nn=30))
    cpu = system.cpu_model()
    rt = backends.get_runtime(backend, device)
    dev_name = rt.device_name
    out = []
    for i in (1, 2):
        dep, Tg = fr[i]
        pc, _ = points_from_depth(dep, K, None, stride=STRIDE)
        pc = pc[pc[:, 2] < MAX_RANGE]
        wl = f"3DMatch frame {i:06d} against the map of 000000 ({pc.shape[0]} points, stride {STRIDE})"

        def score(T, Tg=Tg):
            et, er = pose_errors(T, Tg)
            return {"translation_error_m": (et, "m"), "rotation_error_deg": (er, "deg")}

        src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pc)) if icp else None

        def run_icp(st, src=src):
            st["T"] = o3d.pipelines.registration.registration_icp(
                src, tgt, 0.05, T0, o3d.pipelines.registration.TransformationEstimationPointToPlane(),
                o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=30)).transformation

        def run_ours(st, pc=pc, on_device=None):
            st["r"] = register(pc, field, T0, backend=backend, device=device, on_device=on_device)

        def check(r):
            if r.status == "diverged":
                raise AssertionError(f"localisation diverged (rms {r.rms:.4f} m, inliers {r.inliers:.2f})")

        if icp:
            out.append(Case(kernel="slam_localise", impl=f"open3d_icp_{i}", backend="open3d", device="cpu",
                            device_name=cpu, workload=wl, prepare=lambda: {}, run=run_icp, fetch=lambda st: st["T"],
                            score=score, work=[Work("frames_per_s", 1.0, "frames/s")], threads=None, anchor=True,
                            label=f"open3d_icp_{i}",
                            params={"method": "point-to-plane ICP", "max_correspondence": 0.05, "target_voxel": 0.01},
                            versions=system.package_versions(("numpy", "open3d"))))
        # the default search (on the device for Taichi and on CUDA, on the host for numpy and Warp's
        # CPU) and, on Taichi / Warp, the other one beside it
        default_dev = search_on_device_default(None, rt.backend, rt.device)
        searches = [(f"hpec_{i}", None, default_dev)]
        if backend != "numpy":
            searches.append((f"hpec_{'host' if default_dev else 'device'}search_{i}", not default_dev, not default_dev))
        for impl, od, on_dev in searches:
            out.append(Case(kernel="slam_localise", impl=impl, backend=backend, device=device, device_name=dev_name,
                            workload=wl, prepare=lambda: {}, run=lambda st, f=run_ours, od=od: f(st, on_device=od),
                            fetch=lambda st: st["r"], check=check, score=lambda r, s=score: s(r.T),
                            work=[Work("frames_per_s", 1.0, "frames/s")], threads=None, label=impl,
                            params={"method": "robust LM on the distance field", "resolution": RES,
                                    "backend": "EDT and the normal equations on this backend, the search "
                                               + ("on the device" if on_dev else "on the host (6x6 solves)")},
                            versions=system.package_versions(("numpy", "taichi", "warp-lang"))))
    return out


def pipeline_rows(folder, backend: str, device: str, bounds: str | None = None,
                  device_rectify: bool | None = None, device_search: bool | None = None,
                  device_plan: bool | None = None, warmup: bool = True,
                  stereo_ahead: bool | None = None, field_radius: int | None = None) -> list[dict]:
    """`hpec slam` on ``folder``: one ``ms_median`` row per stage (over the frames that ran it)
    and for the whole frame, plus the frame counts and, on EuRoC, the gyro rotation check.
    ``bounds``: the map's (None: unbounded, block-sparse; "auto": a dense box);
    ``device_rectify``, ``device_search``, ``device_plan``: as :class:`hpec.slam.pipeline.SlamParams`
    (None: on the device on CUDA; the search on Taichi's CPU too); ``stereo_ahead``: as there (None: on for Warp on CUDA); ``field_radius``:
    the distance field's truncation in voxels, as there (None: exact). ``warmup``: run the
    whole source once first and discard its
    times (the first frames compile and load every kernel: Taichi's took ~0.7 s a kernel on the
    H100), reporting that run's mean frame beside as ``total`` ``ms_mean_first_run``."""
    import json
    import tempfile
    from datetime import datetime, timezone

    from hpec.slam import pipeline

    with tempfile.TemporaryDirectory() as d:
        params = pipeline.SlamParams(backend=backend, device=device, bounds=bounds, device_rectify=device_rectify,
                                     device_search=device_search, device_plan=device_plan,
                                     stereo_ahead=stereo_ahead, field_radius=field_radius)
        cold = pipeline.run(folder, d, params, write=False) if warmup else None
        r = pipeline.run(folder, d, params, write=False)
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    base = {"kernel": "slam_pipeline", "backend": backend, "device": device,
            "device_name": backends.get_runtime(backend, device).device_name,
            "workload": f"{folder} ({r['frames']} frames)", "commit": system.commit(), "host": system.host(),
            "timestamp": stamp, "threads": None, "versions": json.dumps(system.package_versions(("numpy", "taichi")))}
    out = []

    setup = {"map": "unbounded" if bounds is None else bounds,
             "rectify": "device" if params.rectify_on_device else "host",
             "search": "device" if params.search_on_device else "host",
             "plan": "wavefront on the device" if params.plan_on_device else "A* on the host",
             "stereo_ahead": ("the next pair matched on a second CUDA stream" if r["concurrent"] else
                              "the next pair matched first, on the same queue" if r["stereo_ahead"] else "off"),
             "field": "exact" if field_radius is None else f"truncated at {field_radius} voxels",
             "warmup": "a first run of the whole source, its times discarded" if warmup else "none"}

    def row(impl, metric, v, unit, n, **extra):
        out.append({**base, "impl": impl, "metric": metric, "value": float(v), "unit": unit, "repeats": n,
                    "min": float(v), "max": float(v), "iqr": 0.0,
                    "params": json.dumps({"stage": impl, **setup, **extra})})

    for s in list(pipeline.STAGES) + ["total"]:
        v = [t[s] for t in r["timing"] if t[s] > 0]
        if v:
            row(s, "ms_median", np.median(v), "ms", len(v))
    # the median frame does not plan (one in plan_every does): the mean over every frame, and the
    # rate it gives, count the planning too
    tot = [t["total"] for t in r["timing"]]
    if tot:
        # each frame's total and, for the frames that ran it, each stage's (where the spikes lie)
        stages_ms = {s: [t[s] for t in r["timing"]] for s in pipeline.STAGES if any(t[s] > 0 for t in r["timing"])}
        row("total", "ms_mean", np.mean(tot), "ms", len(tot), frames_ms=[round(v, 3) for v in tot],
            stages_ms=stages_ms)
        row("end_to_end", "frames_per_s", 1e3 * len(tot) / sum(tot), "frames/s", len(tot))
        # the loop's wall time, its queued device work finished: what the rows' sum may leave out
        row("end_to_end", "frames_per_s_wall", len(tot) / r["wall_s"], "frames/s", len(tot))
    # the plans, the map and the source opened before the first frame (not in any frame's row)
    row("setup", "ms", 1e3 * r["setup_s"], "ms", 1)
    if cold is not None and cold["timing"]:
        row("total", "ms_mean_first_run", np.mean([t["total"] for t in cold["timing"]]), "ms", len(cold["timing"]))
    row("frames", "localised", r["localised"], "frames", r["frames"])
    row("frames", "diverged", r["diverged"], "frames", r["frames"])
    chk = pipeline.gyro_rotation_check(r)
    if chk:
        row("gyro_check", "rotation_difference_deg", chk["difference_deg"], "deg", 1)
    return out
