"""The GPU SLAM prototype's loop (thesis section 4.5, Fig 4-2), per frame:

stereo folder (EuRoC layout): rectify -> SGM -> points; RGB-D folder (3DMatch layout): depth ->
points; then localise against the map (from the previous pose, or a constant-velocity
prediction), integrate the frame into the occupancy grid at that pose, and every ``plan_every``
frames plan from the current position to the goal. A frame whose localisation diverges is
reported and not integrated, so a rejected frame never touches the map. The first frame fixes
the world frame (its camera frame, or its ground-truth pose when the folder has poses).

Writes under ``out``: ``trajectory.tum`` (TUM format: t x y z qx qy qz qw), ``map.npz``
(project format), ``map.bt`` (OctoMap, through pyoctomap, when installed), ``map_occupied.ply``
(Open3D point cloud of the occupied voxels), ``timing.csv`` (ms per stage and frame),
``frames.csv`` (status per frame, and of the plan made at that frame) and ``map.png`` (a
horizontal slice with the trajectory and the last path).
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hpec import backends
from hpec.slam.localise import DistanceField, field_radius_for, register
from hpec.slam.plan import FREE, OCCUPIED, UNKNOWN, astar, cost_grid

STAGES = ("read", "stereo", "points", "localise", "integrate", "field", "plan")


@dataclass
class SlamParams:
    resolution: float = 0.05
    max_range: float = 5.0
    stride: int = 8  # every k-th point goes to the localiser
    num_disparities: int = 64
    paths: int = 8  # SGM aggregation paths, 4 or 8
    plan_every: int = 5
    robot_radius: float = 0.1
    unknown: str = "penalised"
    goal: tuple | None = None  # world point; None: 1.5 m ahead of the first camera
    backend: str = "taichi"
    device: str = "cpu"
    # None: the unbounded map (block-sparse on Taichi / Warp, host-merged keys on numpy); "auto": a dense box on the backend's
    # device, the first camera +- (max_range + 2 m); or (x0, y0, z0, x1, y1, z1) metres
    bounds: tuple | str | None = None
    # frames decoded ahead by as many background threads (a camera driver's buffer); "read" times
    # the loop's wait for the next frame. 0: each frame read in the loop; None: one a CPU core, 2 to
    # 8 (two 752x480 PNGs a frame take about as long as the rest of a frame on an H100: two
    # threads left the loop waiting on ~25 % of its time, studies/NOTES-slam.md)
    prefetch: int | None = None
    # stereo frames rectified on the backend's device (hpec.kernels.remap, bit for bit cv2.remap)
    # straight into the stereo plan's inputs, instead of by OpenCV on the host and uploaded;
    # None: on the device for Taichi / Warp on CUDA, on the host otherwise
    device_rectify: bool | None = None
    # the localiser's Levenberg-Marquardt stops when a step falls below this (radians and metres):
    # 1e-4 is 0.1 mm against 5 cm voxels; ``register``'s own default (1e-6) took ~13 evaluations a
    # EuRoC frame against ~7.5, for trajectories within 1.5 mm and 0.04 deg of each other
    step_tol: float = 1e-4
    # the localiser's whole search on the backend's device (hpec.kernels.register's solve: a
    # read-back every 8 evaluations instead of each) or on the host between evaluations;
    # None: on the device for Taichi / Warp on CUDA, on the host otherwise
    device_search: bool | None = None
    # plans by the wavefront on the backend's device (hpec.kernels.wavefront.route_on_masks: the
    # costs from the map's device masks, the field until the start's cost settles, the path
    # walked down it there) or by A* on the host over a cost grid read back; the same optimal
    # cost, and where paths tie the two may take different ones. None: on the device for
    # Taichi / Warp on CUDA, on the host otherwise
    device_plan: bool | None = None
    # the next stereo pair rectified and matched while this frame is localised, mapped and
    # planned (two stereo plans used in turn; needs device rectification): on a second CUDA
    # stream for Warp on CUDA, where the match's GPU time should hide behind the host-bound
    # stages; on one queue in order elsewhere (the same results, no overlap: Taichi has no
    # streams). None: on for Warp on CUDA (H100: 234-238 against 201-207 frames/s without the
    # frames' decoding, three runs each, studies/NOTES-slam.md), off elsewhere
    stereo_ahead: bool | None = None
    # the distance field the localiser samples, truncated this many voxels out (hpec.kernels.edt:
    # the squared distance capped at (radius + 1)^2, a thread a voxel instead of a serial walk a
    # line); the localiser's sums are the exact field's bit for bit while radius >= its cutoff
    # (3 Huber widths: 6 voxels) + 3 = 9. None (the default): the exact transform. Measured: on an
    # H200 the truncated field's passes took 0.18 ms a frame of GPU time against ~0.47 exact, but
    # end to end two alternated pairs gave 200.4 / 203.3 frames/s against 220.1 / 199.5 (the loop
    # waits on the host there), and on this VM's CPU it is 2.5-3.4x slower (57 reads a voxel
    # against the line walk's few): an option until a lease shows it faster end to end
    field_radius: int | None = None

    def __post_init__(self):
        if not (self.resolution > 0 and self.max_range > 0):
            raise ValueError("resolution and max_range must be positive")
        if not (isinstance(self.stride, int) and self.stride >= 1 and isinstance(self.plan_every, int)
                and self.plan_every >= 1):
            raise ValueError("stride and plan_every must be positive integers")
        if self.prefetch is not None and not (isinstance(self.prefetch, int) and 0 <= self.prefetch <= 64):
            raise ValueError(f"prefetch must be None or an integer from 0 to 64 frames, got {self.prefetch!r}")
        if not (isinstance(self.step_tol, (int, float)) and 0 < self.step_tol < 1e-2):
            raise ValueError(f"step_tol must be a number in (0, 0.01) (radians and metres), got {self.step_tol!r}")
        if self.paths not in (4, 8):
            raise ValueError(f"paths must be 4 or 8, got {self.paths!r}")
        for name, verb in (("device_rectify", "rectifies"), ("device_search", "searches"), ("device_plan", "plans"),
                           ("stereo_ahead", "matches each pair in turn")):
            v = getattr(self, name)
            if v not in (None, True, False):
                raise ValueError(f"{name} must be True, False or None, got {v!r}")
            if v and self.backend == "numpy":
                raise ValueError(f"{name} needs the taichi or warp backend (numpy {verb} on the host)")
        if self.stereo_ahead and not self.rectify_on_device:
            raise ValueError("stereo_ahead needs device rectification (device_rectify True, or None on CUDA)")
        if not (self.field_radius is None or (isinstance(self.field_radius, int) and not isinstance(self.field_radius, bool)
                                              and self.field_radius >= field_radius_for(6.0, 1.0))):
            raise ValueError(f"field_radius must be None (exact) or a whole number of voxels >= "
                             f"{field_radius_for(6.0, 1.0)} (the localiser's cutoff, 6 voxels, + 3), got {self.field_radius!r}")
        if self.bounds is not None and self.bounds != "auto":
            b = np.asarray(self.bounds, dtype=float).reshape(-1)
            if b.shape != (6,) or not np.isfinite(b).all() or not (b[:3] < b[3:]).all():
                raise ValueError(f"bounds must be 'auto' or x0,y0,z0,x1,y1,z1 with each min < max, got {self.bounds!r}")

    @property
    def rectify_on_device(self) -> bool:
        return backends.on_device_default(self.device_rectify, self.backend, self.device)

    @property
    def search_on_device(self) -> bool:
        from hpec.kernels.register import search_on_device_default

        return search_on_device_default(self.device_search, self.backend, self.device)

    @property
    def match_ahead(self) -> bool:
        if self.stereo_ahead is None:
            return self.backend == "warp" and self.device.startswith("cuda") and self.rectify_on_device
        return bool(self.stereo_ahead)

    @property
    def prefetch_frames(self) -> int:
        if self.prefetch is not None:
            return self.prefetch
        return min(8, max(2, os.cpu_count() or 2))

    @property
    def plan_on_device(self) -> bool:
        return backends.on_device_default(self.device_plan, self.backend, self.device)

    def box(self, first_camera) -> np.ndarray | None:
        """The map's (2, 3) bounds for a run whose first camera sits at ``first_camera``, or None."""
        if self.bounds is None:
            return None
        if self.bounds == "auto":
            c = np.asarray(first_camera, float)
            return np.stack([c - self.max_range - 2.0, c + self.max_range + 2.0])
        return np.asarray(self.bounds, float).reshape(2, 3)


@dataclass
class FrameSource:
    kind: str  # "stereo" or "rgbd"
    frames: list  # (timestamp, payload) ; payload per kind
    gt_first: np.ndarray | None = None
    meta: dict = field(default_factory=dict)


def open_source(path) -> FrameSource:
    import cv2

    p = Path(path)
    mav0 = p / "mav0" if (p / "mav0").is_dir() else p
    if (mav0 / "cam0" / "data.csv").is_file():
        from hpec.stereo import geometry as g

        rect = g.Rectifier(g.load_euroc(mav0))
        frames = []
        for f in sorted((mav0 / "cam0" / "data").glob("*.png")):
            r = mav0 / "cam1" / "data" / f.name
            if r.is_file():
                frames.append((int(f.stem) * 1e-9, (f, r)))
        if not frames:
            raise ValueError(f"{p}: no stereo pairs under mav0/cam0/data and cam1/data")
        return FrameSource("stereo", frames, None, {"rectifier": rect, "mav0": mav0})
    seq = [q for q in sorted(p.glob("seq-*"))] or [p]
    intr = p / "camera-intrinsics.txt"
    if intr.is_file():
        frames = []
        for s in seq:
            for d in sorted(s.glob("frame-*.depth.png")):
                stem = d.name[: -len(".depth.png")]
                pose = s / f"{stem}.pose.txt"
                frames.append((float(int(stem.split("-")[1])) / 30.0, (d, pose if pose.is_file() else None)))
        if not frames:
            raise ValueError(f"{p}: no frame-*.depth.png")
        K = np.loadtxt(intr)
        first_pose = frames[0][1][1]
        return FrameSource("rgbd", frames, np.loadtxt(first_pose) if first_pose else None, {"K": K})
    raise ValueError(f"{p}: neither a EuRoC folder (mav0/cam0/data.csv) nor an RGB-D folder (camera-intrinsics.txt)")


def _read(kind: str, n: int, payload):
    """One frame's images: (left, right) grey for stereo, (depth,) for RGB-D."""
    import cv2

    if kind == "stereo":
        left = cv2.imread(str(payload[0]), cv2.IMREAD_GRAYSCALE)
        right = cv2.imread(str(payload[1]), cv2.IMREAD_GRAYSCALE)
        if left is None or right is None or left.shape != right.shape:
            raise ValueError(f"frame {n}: unreadable pair or sizes differ ({payload[0].name})")
        return left, right
    dep = cv2.imread(str(payload[0]), cv2.IMREAD_UNCHANGED)
    if dep is None:
        raise ValueError(f"frame {n}: unreadable depth {payload[0]}")
    return (dep,)


def decoded_frames(src: FrameSource, prefetch: int):
    """Yields (n, t, images) in order, ``prefetch`` frames decoded ahead by as many threads
    (OpenCV's decoders release the GIL); an unreadable frame raises when its turn comes."""
    if prefetch == 0:
        for n, (t, payload) in enumerate(src.frames):
            yield n, t, _read(src.kind, n, payload)
        return
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=prefetch, thread_name_prefix="hpec-read") as pool:
        todo = iter(enumerate(src.frames))
        ahead = deque()
        for n, (t, payload) in todo:
            ahead.append((n, t, pool.submit(_read, src.kind, n, payload)))
            if len(ahead) > prefetch:
                break
        while ahead:
            n, t, fut = ahead.popleft()
            nxt = next(todo, None)
            if nxt is not None:
                ahead.append((nxt[0], nxt[1][0], pool.submit(_read, src.kind, nxt[0], nxt[1][1])))
            try:
                images = fut.result()
            except BaseException:
                for _, _, f in ahead:
                    f.cancel()
                raise
            yield n, t, images


class _DeviceRectifier:
    """The two remap plans of a calibration and the stereo plan they feed (``rectify_on_device``)."""

    def __init__(self, rect, params):
        from hpec import stereo
        from hpec.kernels import remap

        w, h = (int(v) for v in rect.calib.image_size)
        self.rect = rect
        self.remaps = [remap.plan((h, w), mx, my, backend=params.backend, device=params.device)
                       for mx, my in rect.maps]
        shape = rect.maps[0][0].shape
        _, num_d = stereo.check_range(shape[1], 0, params.num_disparities)
        self.plan = stereo.make_plan("sgm", shape, 0, num_d, stereo.SGMParams(paths=params.paths),
                                     backend=params.backend, device=params.device)

    def match(self, left, right):
        self.rect.check_pair(left, right)
        for r, img, dst in zip(self.remaps, (left, right), (self.plan.left, self.plan.right)):
            r.upload(img)
            r.run(dst=dst)
        self.plan.run()
        return self.plan


def _matched_ahead(frames, rectifiers, queues, ms_next):
    """Yields (n, t, images, stereo plan) with each pair's match queued one frame ahead: the
    pair n + 1 read and its match queued on the side queue (into the other of the two
    ``rectifiers``) before frame n is given, whose match the main queue then waits for. The
    host time of that read and queueing is added to ``ms_next`` (stages "read", "stereo"), which
    the caller moves into frame n's row: the loop's time while it was spent. A pair that cannot be
    read or matched raises after frame n is given, as it would matching each pair in its frame."""
    held = None
    while True:
        failed = None
        r0 = a = time.perf_counter()
        try:
            nxt = next(frames, None)
            ms_next["read"] += (time.perf_counter() - r0) * 1e3
            a = time.perf_counter()
            if nxt is not None:
                n, t, images = nxt
                with queues.side():
                    plan = rectifiers[n % 2].match(*images)
                nxt = (n, t, images, plan, queues.mark())
        except Exception as e:  # noqa: BLE001 - raised below, once the frame before it is processed
            failed, nxt = e, None
        ms_next["stereo"] += (time.perf_counter() - a) * 1e3
        if held is not None:
            queues.join(held[4])
            yield held[:4]
        if failed is not None:
            raise failed
        if nxt is None:
            return
        held = nxt


def _quat(R):
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_quat()  # x y z w


def run(source_path, out, params: SlamParams = SlamParams(), progress=None, write: bool = True) -> dict:
    """The loop over ``source_path``'s frames; the outputs under ``out`` unless ``write`` is
    false (a benchmark wants only the returned timings)."""
    from hpec.kernels import points as points_kernel
    from hpec.ogrid import OccupancyGrid, points_from_depth

    t_setup = time.perf_counter()
    src = open_source(source_path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    first = src.gt_first if src.gt_first is not None else np.eye(4)
    grid = OccupancyGrid(params.resolution, bounds=params.box(first[:3, 3]), backend=params.backend,
                         device=params.device)
    T_prev = T_prev2 = pp = rp = None  # pp: the disparity-points plan, rp: the device rectifier (Taichi / Warp)
    field_, traj, rows, timing, path = None, [], [], [], None
    ahead = src.kind == "stereo" and params.match_ahead
    queues = backends.TwoStreams(backends.get_runtime(params.backend, params.device)) if ahead else None
    frames = decoded_frames(src, params.prefetch_frames)
    ms_next = {"read": 0.0, "stereo": 0.0}
    if ahead:  # two rectifier + stereo plans in turn, the next pair's match queued on the side queue
        frames = _matched_ahead(frames, [_DeviceRectifier(src.meta["rectifier"], params) for _ in range(2)], queues,
                                ms_next)
    elif src.kind == "stereo" and params.rectify_on_device:  # its plans made before the loop, as the pair ahead's
        rp = _DeviceRectifier(src.meta["rectifier"], params)
    t_loop = time.perf_counter()
    setup_s = t_loop - t_setup
    with queues.main() if ahead else contextlib.nullcontext():
        while True:
            r0 = time.perf_counter()
            nxt = next(frames, None)
            if nxt is None:
                break
            ms = dict.fromkeys(STAGES, 0.0)
            if ahead:
                n, t, images, sp = nxt
                ms.update(ms_next)
                ms_next.update(read=0.0, stereo=0.0)
            else:
                n, t, images = nxt
                ms["read"] = (time.perf_counter() - r0) * 1e3
            planned = None  # the plan made at this frame, if any (``path`` keeps the last one)
            a = time.perf_counter()
            if src.kind == "stereo":
                from hpec import stereo

                rect = src.meta["rectifier"]
                # ahead: matched (or being matched) on the side queue, its time in the row of the frame before
                if not ahead:
                    if params.rectify_on_device:  # the raw pair up, rectified into the stereo plan's inputs there (rp: before the loop)
                        sp = rp.match(*images)
                    else:
                        lr, rr = rect.rectify(*images)
                        sp = stereo.match_plan(lr, rr, num_disparities=params.num_disparities,
                                               params=stereo.SGMParams(paths=params.paths), backend=params.backend,
                                               device=params.device)
                    ms["stereo"] = (time.perf_counter() - a) * 1e3
                b = time.perf_counter()
                if params.backend == "numpy":
                    from hpec.stereo.geometry import points_from_disparity

                    cam_pts, _ = points_from_disparity(stereo.disparity_from_fixed(sp.fetch(), 0), rect.Q,
                                                       max_depth=params.max_range)
                else:  # points from the disparity where it lies; the localiser reads the camera-frame ones
                    shape = rect.maps[0][0].shape
                    if pp is None or pp.shape != shape:
                        pp = points_kernel.plan(shape, rect.Q, max_depth=params.max_range, backend=params.backend,
                                                device=params.device)
                    pp.run(disp=sp.device_disparity())
                    # the localiser's every stride-th point gathered on the device, in pixel order
                    # (the whole (H * W, 3) array read back and compacted on the host was 4.3 MB a
                    # 752x480 frame); one number crosses
                    npts, sub = pp.valid_points(params.stride)
            else:
                dep = images[0]
                b = time.perf_counter()
                cam_pts, _ = points_from_depth(dep, src.meta["K"], None)
                cam_pts = cam_pts[np.linalg.norm(cam_pts, axis=1) < params.max_range]
            if src.kind != "stereo" or params.backend == "numpy":
                npts, sub = cam_pts.shape[0], cam_pts[:: params.stride]
            ms["points"] = (time.perf_counter() - b) * 1e3
            status = "no points"
            if npts >= 50:
                c = time.perf_counter()
                if field_ is None:
                    T = src.gt_first if src.gt_first is not None else np.eye(4)
                    status = "first frame"
                else:
                    guess = T_prev if T_prev2 is None else T_prev @ np.linalg.inv(T_prev2) @ T_prev
                    r = register(sub, field_, guess, tol=params.step_tol, backend=params.backend, device=params.device,
                                 on_device=params.search_on_device)
                    T, status = r.T, r.status
                    if status == "diverged":  # try the previous pose before giving up on the frame
                        r2 = register(sub, field_, T_prev, tol=params.step_tol, backend=params.backend,
                                      device=params.device, on_device=params.search_on_device)
                        if r2.status != "diverged":
                            T, status = r2.T, r2.status
                ms["localise"] = (time.perf_counter() - c) * 1e3
                if status != "diverged":
                    d = time.perf_counter()
                    if src.kind == "stereo" and params.backend != "numpy":  # world points on the device, into the map
                        pp.run(T[:3, :3], T[:3, 3], disp=sp.device_disparity())
                        world = pp.points
                    else:
                        world = cam_pts @ T[:3, :3].T + T[:3, 3]
                    grid.insert_point_cloud(world, T[:3, 3], max_range=params.max_range)
                    ms["integrate"] = (time.perf_counter() - d) * 1e3
                    e = time.perf_counter()
                    # on the device for a bounded map; exact unless field_radius truncates it
                    # the previous frame's field handed over (its rows reused): nothing else holds it
                    field_ = DistanceField.from_grid(grid, radius=params.field_radius, reuse=field_) or field_
                    ms["field"] = (time.perf_counter() - e) * 1e3
                    T_prev2, T_prev = T_prev, T
                    traj.append((t, T))
                    if n % params.plan_every == 0 or n == len(src.frames) - 1:
                        f = time.perf_counter()
                        path = planned = _plan(grid, field_, T, params, traj[0][1])
                        ms["plan"] = (time.perf_counter() - f) * 1e3
            ms["total"] = sum(ms[s] for s in STAGES)
            rows.append({"frame": n, "t": t, "status": status, "points": int(npts),
                         "plan": planned["status"] if planned else ""})
            timing.append({"frame": n, **{k: round(v, 3) for k, v in ms.items()}})
            if progress:
                progress(n + 1, len(src.frames), status)
    if params.backend != "numpy":  # the last frame's queued work finished: the loop's wall time is the run's
        backends.get_runtime(params.backend, params.device).synchronize()
    wall_s = time.perf_counter() - t_loop
    if write:
        _write(out, grid, traj, rows, timing, path, params)
    return {"frames": len(rows), "localised": sum(r["status"] in ("converged", "max_iterations") for r in rows),
            "diverged": sum(r["status"] == "diverged" for r in rows), "trajectory": traj, "timing": timing,
            "rows": rows, "path": path, "source": src, "wall_s": wall_s, "setup_s": setup_s, "stereo_ahead": ahead,
            "concurrent": bool(queues and queues.concurrent)}


def _plan(grid, field_, T, params, T_first):
    """Plan on a box around the known voxels, the cameras and the goal, from the camera's voxel
    to the goal's; a status (not an exception) when there is no path. Voxel indices are integer
    keys (``floor(x / res)``), so a Taichi / Warp map's state (and its inflation by the robot's
    radius) comes from the device in blocks and equals the host view's voxel for voxel. With
    ``params.plan_on_device`` the costs stay on the device and the wavefront plans there."""
    from hpec.kernels import wavefront
    from hpec.slam.plan import inflation_r2, unknown_cost

    res = params.resolution
    goal_w = np.asarray(params.goal if params.goal is not None else T_first[:3, :3] @ [0, 0, 1.5] + T_first[:3, 3])
    r2 = inflation_r2(res, params.robot_radius)
    rpad = math.isqrt(r2) + 1  # the inflation reaches at most this far past the occupied voxels
    on_device = params.plan_on_device
    # host: (key of the box's voxel (0, 0, 0), int8 state, inflated or None); device: (key, shape,
    # known mask, inflated mask), the masks on the device; None when nothing is known
    known = _known_masks(grid, rpad, r2) if on_device else _known_state(grid, rpad, r2)
    pad = max(4, rpad)
    ends = np.floor(np.vstack([T[:3, 3], T_first[:3, 3], goal_w]) / res).astype(np.int64)
    lo_k, hi_k = ends.min(axis=0), ends.max(axis=0)
    if known is not None:  # the known voxels' box (it came grown by rpad)
        kshape = np.asarray(known[1] if on_device else known[1].shape)
        lo_k = np.minimum(lo_k, known[0] + rpad)
        hi_k = np.maximum(hi_k, known[0] + kshape - 1 - rpad)
    lo_k = lo_k - pad
    shape = tuple(int(v) for v in hi_k - lo_k + pad + 1)
    lo = lo_k * res
    s = tuple(int(v) for v in ends[0] - lo_k)
    g = tuple(int(v) for v in ends[2] - lo_k)
    try:
        if on_device and known is not None:
            r = wavefront.route_on_masks(known[2], known[3], known[1], known[0] - lo_k, shape, s, g,
                                         unknown_cost=unknown_cost(params.unknown), backend=grid.backend,
                                         device=grid.device)
            cells, c = r.path, r.cost
        else:
            state = np.full(shape, UNKNOWN, np.int8)
            inflated = None
            if known is not None:
                o = known[0] - lo_k
                win = tuple(slice(int(a), int(a) + n) for a, n in zip(o, known[1].shape))
                np.copyto(state[win], known[1], where=known[1] != UNKNOWN)
                if known[2] is not None:  # the device's inflation (within the known box + rpad, all of it)
                    inflated = np.zeros(shape, bool)
                    inflated[win] = known[2]
            cost = cost_grid(state, res, params.robot_radius, unknown=params.unknown, backend=params.backend,
                             device=params.device, inflated=inflated)
            if on_device:  # nothing known yet: the wavefront on the device over the uniform grid
                r = wavefront.route(cost, s, g, backend=grid.backend, device=grid.device)
                cells, c = r.path, r.cost
            else:
                cells, c = astar(cost, s, g)
    except ValueError as e:
        return {"status": f"no path: {e}", "goal": goal_w}
    return {"status": "ok", "goal": goal_w, "cost": c, "points": (np.array(cells) + 0.5) * res + lo}


def _known_masks(grid, pad: int, r2: int):
    """(integer key of voxel (0, 0, 0), shape, known mask, inflated mask) on a Taichi / Warp map's
    device over the known voxels' box grown by ``pad`` (as :func:`_known_state`, nothing read
    back), or None when nothing is known."""
    from hpec.kernels.edt import within_mask

    if grid.backend == "numpy":
        raise ValueError("planning on the device needs a Taichi or Warp map")
    got = grid.device_masks("state", pad)
    if got is None:
        return None
    key0, shape, known, occ = got
    return key0, tuple(int(v) for v in shape), known, within_mask(occ, shape, r2, backend=grid.backend,
                                                                    device=grid.device)


def _known_state(grid, pad: int = 0, r2: int | None = None):
    """(integer key floor(x / res) of voxel (0, 0, 0), int8 state (UNKNOWN / FREE / OCCUPIED),
    inflation or None) of the known voxels' bounding box grown by ``pad``, or None when nothing is
    known. A Taichi / Warp map (bounded or block-sparse) builds the state from two device masks
    (known, occupied) over that box, not from the whole map, and with ``r2`` the inflation too
    (the voxels within squared distance ``r2`` of an occupied one, by the EDT on the device:
    ``pad`` must reach past them); a numpy map from its keys (inflation None: the planner's
    cost grid takes its own EDT), its box grown by ``pad`` the same way (unknown there)."""
    from hpec.kernels.edt import within_mask
    from hpec.kernels.raycast import TREE_MAX, unpack

    if grid.backend != "numpy":
        got = grid.device_masks("state", pad)
        if got is None:
            return None
        key0, shape, known, occ = got
        kn, oc = _host_mask(known, shape), _host_mask(occ, shape)
        st = np.where(oc, OCCUPIED, np.where(kn, FREE, UNKNOWN)).astype(np.int8)
        inflated = None
        if r2 is not None:
            inflated = (_host_mask(within_mask(occ, shape, r2, backend=grid.backend, device=grid.device), shape)
                        if oc.any() else np.zeros(st.shape, bool))
        return key0, st, inflated
    keys, values = grid.keys()
    if keys.size == 0:
        return None
    k = unpack(keys) - TREE_MAX
    lo = k.min(axis=0) - pad
    st = np.full(tuple(int(v) for v in k.max(axis=0) - lo + pad + 1), UNKNOWN, np.int8)
    kk = k - lo
    st[kk[:, 0], kk[:, 1], kk[:, 2]] = np.where(values > grid.sensor.threshold, OCCUPIED, FREE)
    return lo, st, None


def _host_mask(mask, shape) -> np.ndarray:
    return backends.to_host(mask).reshape(tuple(int(v) for v in shape)) != 0


def _write(out, grid, traj, rows, timing, path, params):
    with open(out / "trajectory.tum", "w") as f:
        for t, T in traj:
            q = _quat(T[:3, :3])
            f.write(f"{t:.9f} {T[0, 3]:.6f} {T[1, 3]:.6f} {T[2, 3]:.6f} {q[0]:.6f} {q[1]:.6f} {q[2]:.6f} {q[3]:.6f}\n")
    for name, tab in (("frames.csv", rows), ("timing.csv", timing)):
        with open(out / name, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(tab[0]))
            w.writeheader()
            w.writerows(tab)
    grid.save(out / "map.npz")
    try:
        grid.export_bt(out / "map.bt")
    except (ImportError, AttributeError):
        pass
    occ = grid.occupied_voxels()
    try:
        import open3d as o3d

        o3d.io.write_point_cloud(str(out / "map_occupied.ply"), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(occ)))
    except ImportError:
        pass
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    if occ.shape[0]:
        ax.scatter(occ[:, 0], occ[:, 2], s=1, c="k", alpha=0.3, label="occupied (all heights)")
    if traj:
        p = np.array([T[:3, 3] for _, T in traj])
        ax.plot(p[:, 0], p[:, 2], "b.-", label="trajectory")
    if path and path.get("status") == "ok":
        ax.plot(path["points"][:, 0], path["points"][:, 2], "r-", label=f"path (cost {path['cost']:.2f})")
    ax.set_xlabel("x, m")
    ax.set_ylabel("z, m")
    ax.set_aspect("equal")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "map.png", dpi=100)
    plt.close(fig)


def gyro_rotation_check(result) -> dict | None:
    """EuRoC: the rotation between the first and last localised frames against the integrated
    gyro (imu0, rotated into the rectified left camera's frame): angles and their difference."""
    src = result["source"]
    if src.kind != "stereo" or len(result["trajectory"]) < 2:
        return None
    from fiducial_nav.so3 import exp_so3, log_so3
    from hpec.stereo.geometry import _read_opencv_yaml

    mav0 = src.meta["mav0"]
    imu = np.loadtxt(mav0 / "imu0" / "data.csv", delimiter=",", comments="#")
    (t0, T0), (t1, T1) = result["trajectory"][0], result["trajectory"][-1]
    sel = (imu[:, 0] * 1e-9 >= t0) & (imu[:, 0] * 1e-9 <= t1)
    R = np.eye(3)
    ts, w = imu[sel, 0] * 1e-9, imu[sel, 1:4]
    for k in range(len(ts) - 1):
        R = R @ exp_so3(w[k] * (ts[k + 1] - ts[k]))
    T_BS = np.asarray(_read_opencv_yaml(mav0 / "cam0" / "sensor.yaml")["T_BS"])  # cam0 -> body
    R_cs = src.meta["rectifier"].R1 @ T_BS[:3, :3].T  # body (imu) -> rectified cam0
    R_gyro_cam = R_cs @ R @ R_cs.T
    R_est = T0[:3, :3].T @ T1[:3, :3]
    return {"gyro_deg": math.degrees(np.linalg.norm(log_so3(R_gyro_cam))),
            "estimated_deg": math.degrees(np.linalg.norm(log_so3(R_est))),
            "difference_deg": math.degrees(np.linalg.norm(log_so3(R_gyro_cam.T @ R_est))),
            "seconds": t1 - t0}
