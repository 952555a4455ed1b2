"""3D log-odds occupancy mapping with OctoMap's semantics.

:class:`OccupancyGrid` inserts scans exactly as ``OcTree::insertPointCloud`` (``lazy_eval=False``)
does: voxel boundaries on multiples of the resolution from the world origin, the DDA of
``computeRayKeys``, each voxel updated once per scan, occupied preferred over free, updates
clamped. Two layouts, one API:

- ``bounds=None``: a map growing without bound. On Taichi / Warp block-sparse on the device
  (:class:`hpec.kernels.raycast.BlockMap`: 8^3-voxel blocks of float32 log-odds allocated on
  first touch, found through a host index of block keys); on numpy (the reference) sorted voxel
  keys with float32 log-odds on the host, the scan's voxels merged there.
- ``bounds=(min corner, max corner)``: a dense box of float32 log-odds on the backend's device
  (:class:`hpec.kernels.raycast.BoxMap`), the whole insertion done there; voxels outside the
  box are clipped and counted in the report.

Where OctoMap's arithmetic is ambiguous (a ray through a voxel edge or corner, where two tMax
are equal), the walk takes OctoMap's choice (the last axis of the tie), because the same
float32/double operations are done in the same order; maps agree voxel for voxel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hpec.kernels import raycast
from hpec.kernels._checks import check_count, finite_rows, real_array


def logodds(p: float) -> np.float32:
    """OctoMap's ``logodds``: log(p / (1 - p)) in double, stored as float."""
    return np.float32(math.log(p / (1.0 - p)))


@dataclass(frozen=True)
class SensorModel:
    """Inverse sensor model; defaults are OctoMap's (hit 0.7, miss 0.4, clamping 0.1192 / 0.971,
    occupancy threshold 0.5). Log-odds are float32, as OctoMap stores them."""

    prob_hit: float = 0.7
    prob_miss: float = 0.4
    clamping_min: float = 0.1192
    clamping_max: float = 0.971
    occupancy_threshold: float = 0.5

    def __post_init__(self):
        for name in ("prob_hit", "prob_miss", "clamping_min", "clamping_max", "occupancy_threshold"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 < v < 1.0):
                raise ValueError(f"{name} must be a probability in (0, 1), got {v!r}")
        if not self.prob_miss < 0.5 < self.prob_hit:
            raise ValueError(f"need prob_miss < 0.5 < prob_hit, got {self.prob_miss} and {self.prob_hit}")
        if not self.clamping_min < self.clamping_max:
            raise ValueError(f"clamping_min must be < clamping_max, got {self.clamping_min} and {self.clamping_max}")

    @property
    def hit(self) -> np.float32:
        return logodds(self.prob_hit)

    @property
    def miss(self) -> np.float32:
        return logodds(self.prob_miss)

    @property
    def clamp(self) -> tuple[np.float32, np.float32]:
        return logodds(self.clamping_min), logodds(self.clamping_max)

    @property
    def threshold(self) -> np.float32:
        return logodds(self.occupancy_threshold)


@dataclass
class InsertionReport:
    """What one insertion did: points given, dropped (NaN/inf), outside the key range, beyond
    max_range (free ray only), clipped by a bounded grid (end voxels outside it; rays that
    crossed its edge), and voxels updated free and occupied."""

    points: int = 0
    non_finite: int = 0
    outside: int = 0
    beyond_max_range: int = 0
    clipped_points: int = 0
    clipped_rays: int = 0
    free_voxels: int = 0
    occupied_voxels: int = 0
    extra: dict = field(default_factory=dict)


class OccupancyGrid:
    """A log-odds voxel map, OctoMap-exact insertion (see the module docstring).

    Args:
        resolution: voxel edge in metres.
        bounds: None (grows without bound: block-sparse on Taichi / Warp, host-merged keys on
            numpy) or (min corner, max corner) in metres: a dense box of the voxels containing
            those corners and all between, on the device.
        sensor: inverse sensor model (OctoMap's defaults).
        backend, device: where rays are cast (and, with bounds, where the map lives).
    """

    def __init__(self, resolution: float, *, bounds=None, sensor: SensorModel | None = None, backend: str = "numpy",
                 device: str = "cpu"):
        if isinstance(resolution, bool) or not isinstance(resolution, (int, float)) or not math.isfinite(resolution) \
                or resolution <= 0:
            raise ValueError(f"resolution must be a positive finite number of metres, got {resolution!r}")
        self.resolution = float(resolution)
        self.sensor = sensor or SensorModel()
        if not isinstance(self.sensor, SensorModel):
            raise TypeError(f"sensor must be a SensorModel, got {type(self.sensor).__name__}")
        from hpec import backends

        self.backend = backends.check_backend(backend)
        self.device = backends.normalize_device(device)
        backends.get_runtime(self.backend, self.device)  # unavailable targets fail here, not at the first scan
        self._keys = np.empty(0, np.int64)  # sorted packed keys (with bounds: a view of the box, see _view)
        self._values = np.empty(0, np.float32)
        self._box = None
        self._blocks = None
        self.bounds = None
        if bounds is not None:
            try:
                b = np.asarray(bounds, np.float64)
            except (TypeError, ValueError):
                b = np.empty(0)
            if b.shape != (2, 3) or not np.isfinite(b).all() or np.any(b[0] >= b[1]):
                raise ValueError(f"bounds must be (min corner, max corner), 3 finite numbers each with min < max, "
                                 f"got {bounds!r}")
            (klo, ilo), (khi, ihi) = (raycast.coord_to_key(c, self.resolution) for c in b)
            if not (ilo and ihi):
                raise ValueError(f"bounds {b.tolist()} reach outside OctoMap's key range at resolution {self.resolution}")
            self.bounds = b
            self._box = raycast.BoxMap(klo, khi - klo + 1, backend=self.backend, device=self.device)
        elif self.backend != "numpy":
            self._blocks = raycast.BlockMap(backend=self.backend, device=self.device)
        self._stale = False

    @property
    def _store(self):
        """The device map behind this grid (BoxMap or BlockMap), None for numpy's unbounded one."""
        return self._box if self._box is not None else self._blocks

    def _view(self) -> None:
        """Refresh the host view (sorted keys, log-odds) of a bounded map after insertions."""
        if self._stale:
            self._keys, self._values = self._store.contents()
            self._stale = False

    def __len__(self) -> int:
        """Known voxels."""
        self._view()
        return self._keys.size

    def memory_bytes(self) -> int:
        """Bytes the map holds: with bounds the dense box (4 B of log-odds a voxel, and on Taichi /
        Warp 1 B of scan stamp a voxel and 1 B of flag a 256); without, on Taichi / Warp the
        block pool as allocated (2 KiB a block), its index and the scan window (1 B a voxel), on
        numpy 8 per key and 4 per log-odds value."""
        if self._store is not None:
            return self._store.memory_bytes()
        return self._keys.nbytes + self._values.nbytes

    def scratch_bytes(self) -> int:
        """The part of :meth:`memory_bytes` that is per-scan scratch rather than map: the
        block-sparse map's scan window (stamps and flags, kept between scans); 0 for the others
        (the dense box's stamps are the box's own)."""
        return self._blocks.scratch_bytes() if self._blocks is not None else 0

    def insert_point_cloud(self, points, origin, max_range: float = -1.0, discretize: bool = False) -> InsertionReport:
        """Insert one scan (see the module docstring). ``points`` (N, 3), ``origin`` (3,), metres.

        An empty cloud is a no-op with a report. NaN/inf points are dropped and counted.

        A map on Taichi or Warp (bounded or block-sparse) also takes the points as that backend's
        float32 (N, 3) device array (``ti.ndarray``, ``wp.array`` on the map's device, e.g. from
        a GPU depth or stereo stage): nothing is copied through the host (the block-sparse map
        finds the scan's bounding box on the device, and reads the points back only when that
        box leaves OctoMap's key range) and the kernel skips and counts the non-finite points;
        ``discretize`` needs host points.
        """
        o = real_array("origin", origin)
        if o.shape != (3,) or not np.isfinite(o).all():
            raise ValueError(f"origin must be 3 finite numbers, got {np.asarray(origin).tolist()}")
        if isinstance(max_range, bool) or not isinstance(max_range, (int, float)) or math.isnan(max_range):
            raise ValueError(f"max_range must be a number (< 0: unlimited), got {max_range!r}")
        on_device = self._store.device_points(points) if self._store is not None else None
        if on_device is not None:
            return self._insert_device(on_device, o, float(max_range), discretize)
        if not isinstance(points, (np.ndarray, list, tuple)) and hasattr(points, "__cuda_array_interface__"):
            raise TypeError(f"device arrays ({type(points).__name__}) go into a map of the same backend and device "
                            f"(Taichi / Warp); this map is {self.backend}: pass numpy points")
        pts = real_array("points", points)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
        report = InsertionReport(points=int(pts.shape[0]))
        pts, report.non_finite = finite_rows(pts)
        if pts.shape[0] == 0:
            return report
        outside = None
        if discretize:
            outside = int((~raycast.coord_to_key(pts, self.resolution)[1]).sum())  # discretize drops them
            pts = raycast.discretize(pts, self.resolution)
        if self._store is not None:  # the box map takes its points in its device's form; the block map host ones
            p = self._box.upload(pts) if self._box is not None else pts
            counts = self._store.insert(p, o, self.resolution, float(max_range), self.sensor)
            self._stale = True
            free_n, occ_n = int(counts[4]), int(counts[5])
        else:
            free, occupied, counts = raycast.scan_update(pts, o, self.resolution, float(max_range),
                                                         backend=self.backend, device=self.device)
            free_n, occ_n = int(free.size), int(occupied.size)
            self._update(free, self.sensor.miss)
            self._update(occupied, self.sensor.hit)
        report.outside, report.beyond_max_range, report.clipped_points, report.clipped_rays = (int(v) for v in counts[:4])
        if outside is not None:
            report.outside = outside
        report.free_voxels, report.occupied_voxels = free_n, occ_n
        return report

    def _insert_device(self, pts, o, max_range: float, discretize: bool) -> InsertionReport:
        if discretize:
            raise ValueError("discretize=True needs host (numpy) points; device points are inserted as they are")
        report = InsertionReport(points=int(pts.shape[0]))
        if pts.shape[0] == 0:
            return report
        counts = self._store.insert(pts, o, self.resolution, max_range, self.sensor)
        self._stale = True
        report.outside, report.beyond_max_range, report.clipped_points, report.clipped_rays = (int(v) for v in counts[:4])
        report.free_voxels, report.occupied_voxels, report.non_finite = (int(v) for v in counts[4:7])
        return report

    @property
    def on_device(self) -> bool:
        """True for a bounded Taichi / Warp map: its box lives on the device and
        :meth:`device_masks` builds masks there."""
        return self._box is not None and self.backend != "numpy"

    def device_masks(self, kind: str = "occupied", pad: int = 0):
        """Masks built on the device of a bounded Taichi / Warp map (see :attr:`on_device`), or
        None when no voxel is of that kind. ``kind="occupied"``: (integer key floor(x / res) of
        the mask's voxel (0, 0, 0), shape, occupied mask) over the occupied voxels' bounding box
        grown by ``pad`` voxels; ``kind="state"``: (key0, shape, known mask, occupied mask) over
        the known voxels' bounding box grown by ``pad``. Masks are flat uint8 ``ti.ndarray`` or
        3-D uint8 ``wp.array``, 1 where set. The unbounded (block-sparse) Taichi / Warp map builds
        both from its block pool, on its device too."""
        if kind not in ("occupied", "state"):
            raise ValueError(f"kind must be 'occupied' or 'state', got {kind!r}")
        if isinstance(pad, bool) or not isinstance(pad, (int, np.integer)) or pad < 0:
            raise ValueError(f"pad must be an integer >= 0 (voxels), got {pad!r}")
        store = self._blocks if self._blocks is not None else self._box  # block-sparse: from its pool
        if store is None or store.rt.backend == "numpy":
            raise ValueError("device masks need a Taichi or Warp map (numpy's maps live on the host)")
        if kind == "occupied":
            got = store.occupied_mask(self.sensor.threshold, pad)
            return None if got is None else (got[0] - raycast.TREE_MAX, got[1], got[2])
        got = store.known_mask(pad)
        if got is None:
            return None
        key0, shape, known = got
        return key0 - raycast.TREE_MAX, shape, known, store.mask_at(key0, shape, self.sensor.threshold)

    def insert_depth_image(self, depth, intrinsics, pose=None, *, depth_scale: float = 1000.0, max_range: float = -1.0,
                           stride: int = 1) -> InsertionReport:
        """Insert a depth image as a scan from the camera centre (see :func:`points_from_depth`)."""
        points, origin = points_from_depth(depth, intrinsics, pose, depth_scale=depth_scale, stride=stride)
        return self.insert_point_cloud(points, origin, max_range=max_range)

    def insert_disparity(self, disparity, Q, pose=None, *, max_range: float = -1.0,
                         max_depth: float | None = None) -> InsertionReport:
        """Insert a stereo disparity map (float, NaN invalid, as ``hpec.stereo.match`` gives)
        through the reprojection matrix ``Q`` of its rectified pair; ``pose`` (4x4, rectified
        left camera to world) places it, the camera centre being the rays' origin."""
        from hpec.stereo.geometry import points_from_disparity

        pts, _ = points_from_disparity(disparity, Q, max_depth=max_depth)
        T = np.eye(4) if pose is None else np.asarray(pose, np.float64)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise ValueError(f"pose must be a finite 4x4 matrix, got shape {T.shape}")
        return self.insert_point_cloud(pts @ T[:3, :3].T + T[:3, 3], T[:3, 3], max_range=max_range)

    def _find(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position in the sorted keys, found) of each packed key."""
        self._view()
        pos = np.searchsorted(self._keys, codes)
        if not self._keys.size:
            return pos, np.zeros(codes.shape, bool)
        return pos, self._keys[np.minimum(pos, self._keys.size - 1)] == codes

    def _values_at(self, codes: np.ndarray) -> np.ndarray:
        """float32 log-odds of packed keys, NaN where unknown."""
        pos, found = self._find(codes)
        out = np.full(codes.shape, np.nan, np.float32)
        out[found] = self._values[pos[found]]
        return out

    def _update(self, codes: np.ndarray, delta: np.float32) -> None:
        lo, hi = self.sensor.clamp
        pos, known = self._find(codes)
        idx = pos[known]
        self._values[idx] = np.clip(self._values[idx] + delta, lo, hi).astype(np.float32)
        new = codes[~known]
        if new.size:
            vals = np.clip(np.float32(0) + delta, lo, hi).astype(np.float32)
            keys = np.concatenate([self._keys, new])
            values = np.concatenate([self._values, np.full(new.size, vals, np.float32)])
            order = np.argsort(keys, kind="stable")
            self._keys, self._values = keys[order], values[order]

    def log_odds(self, points) -> np.ndarray:
        """float32 log-odds at each point's voxel, NaN where unknown."""
        p = real_array("points", points)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {p.shape}")
        if not np.isfinite(p).all():
            raise ValueError("points must be finite")
        k, inside = raycast.coord_to_key(p, self.resolution)
        out = self._values_at(raycast.pack(k))
        out[~inside] = np.nan
        return out

    def occupancy(self, points) -> np.ndarray:
        """Occupancy probability at each point's voxel, NaN where unknown."""
        lo = self.log_odds(points).astype(np.float64)
        return (1.0 - 1.0 / (1.0 + np.exp(lo))).astype(np.float32)

    def occupied_voxels(self) -> np.ndarray:
        """Centres (M, 3) of voxels whose log-odds exceed the occupancy threshold."""
        self._view()
        occ = self._values > self.sensor.threshold
        return raycast.key_to_coord(raycast.unpack(self._keys[occ]), self.resolution)

    def known_voxels(self) -> tuple[np.ndarray, np.ndarray]:
        """(centres (M, 3), log-odds (M,)) of every voxel the map holds."""
        self._view()
        return raycast.key_to_coord(raycast.unpack(self._keys), self.resolution), self._values.copy()

    def cast_ray(self, origins, directions, max_range: float = -1.0, ignore_unknown: bool = False):
        """First occupied voxel along each ray, as ``OcTree::castRay`` finds it.

        Args:
            origins, directions: (N, 3) (or (3,)) finite; directions need not be unit, not zero.
            max_range: metres (> 0), or <= 0 for none; with ``ignore_unknown`` and no range a ray
                walks to the edge of OctoMap's key space, as OctoMap's does.
            ignore_unknown: step through unknown voxels instead of stopping there.

        Returns:
            (hit (N,) bool, ends (N, 3) float32): for a hit the occupied voxel's centre; otherwise
            the centre of the voxel where the walk stopped (unknown, past max_range or the edge).
        """
        o = np.atleast_2d(real_array("origins", origins))
        d = np.atleast_2d(real_array("directions", directions))
        if o.shape[-1] != 3 or d.shape[-1] != 3 or o.ndim != 2 or d.ndim != 2:
            raise ValueError(f"origins and directions must be (N, 3), got {o.shape} and {d.shape}")
        o, d = np.broadcast_arrays(o, d)
        if not (np.isfinite(o).all() and np.isfinite(d).all()):
            raise ValueError("origins and directions must be finite")
        o32, d32 = o.astype(np.float32), d.astype(np.float32)
        if np.any(np.all(d32 == 0, axis=1)):
            raise ValueError("a ray direction is (0, 0, 0)")
        res = self.resolution
        key, inside = raycast.coord_to_key(o32, res)
        if not inside.all():
            raise ValueError("an origin lies outside OctoMap's key range")
        if self._box is not None and self.backend != "numpy":  # a thread a ray on the map's device
            return self._box.cast_ray(o32, d32, res, self.sensor.threshold, float(max_range), bool(ignore_unknown))
        n = o.shape[0]
        hit = np.zeros(n, bool)
        ends = raycast.key_to_coord(key, res).astype(np.float32)
        thr = self.sensor.threshold
        vals = self._values_at(raycast.pack(key))
        known = ~np.isnan(vals)
        hit[known & (vals > thr)] = True
        active = (known & ~(vals > thr)) | (~known & ignore_unknown)
        direction = d32 / raycast._numpy._norm(d32).astype(np.float32)[:, None]
        step = np.sign(direction).astype(np.int64)
        dir64 = direction.astype(np.float64)
        border = raycast.key_to_coord(key, res) + step * res * 0.5
        with np.errstate(divide="ignore", invalid="ignore"):
            tmax = np.where(step != 0, (border - o32.astype(np.float64)) / dir64, np.finfo(np.float64).max)
            tdelta = np.where(step != 0, res / np.abs(dir64), np.finfo(np.float64).max)
        cur = key.copy()
        idx = np.flatnonzero(active)
        max_sq = max_range * max_range
        while idx.size:
            tm = tmax[idx]
            dim = np.where(tm[:, 0] < tm[:, 1], np.where(tm[:, 0] < tm[:, 2], 0, 2), np.where(tm[:, 1] < tm[:, 2], 1, 2))
            c = cur[idx, dim]
            s = step[idx, dim]
            edge = ((s < 0) & (c == 0)) | ((s > 0) & (c == 2 * raycast.TREE_MAX - 1))
            idx, dim = idx[~edge], dim[~edge]  # OctoMap stops at the edge without a hit
            cur[idx, dim] += step[idx, dim]
            with np.errstate(over="ignore"):
                tmax[idx, dim] += tdelta[idx, dim]
            e = raycast.key_to_coord(cur[idx], res).astype(np.float32)
            ends[idx] = e
            go = np.ones(idx.size, bool)
            if max_range > 0:
                diff = e - o32[idx]
                dist_sq = (diff * diff).astype(np.float64).sum(axis=1)
                go &= ~(dist_sq > max_sq)
            v = self._values_at(raycast.pack(cur[idx]))
            kn = ~np.isnan(v)
            occ = go & kn & (v > thr)
            hit[idx[occ]] = True
            go &= ~occ & (kn | ignore_unknown)
            idx = idx[go]
        return hit, ends

    # ----------------------------------------------------------------------- files and peers

    def save(self, path) -> None:
        """Write the map losslessly (``.npz``: resolution, sensor model, bounds (NaN when none),
        keys, float32 log-odds)."""
        self._view()
        s = self.sensor
        np.savez_compressed(path, format=np.array("hpec-ogrid-1"), resolution=np.float64(self.resolution),
                            sensor=np.array([s.prob_hit, s.prob_miss, s.clamping_min, s.clamping_max,
                                             s.occupancy_threshold], np.float64),
                            bounds=np.full((2, 3), np.nan) if self.bounds is None else self.bounds,
                            keys=self._keys, values=self._values)

    @classmethod
    def load(cls, path, *, backend: str = "numpy", device: str = "cpu") -> "OccupancyGrid":
        """Read a map written by :meth:`save`. Raises ValueError naming what is wrong with the file."""
        with np.load(path, allow_pickle=False) as f:
            if "format" not in f or str(f["format"]) != "hpec-ogrid-1":
                raise ValueError(f"{path}: not an hpec occupancy map (format hpec-ogrid-1)")
            keys, values = f["keys"], f["values"]
            if keys.dtype != np.int64 or values.dtype != np.float32 or keys.shape != values.shape or keys.ndim != 1:
                raise ValueError(f"{path}: keys must be int64 and values float32 of one length")
            if keys.size and (np.any(np.diff(keys) <= 0) or not np.isfinite(values).all()):
                raise ValueError(f"{path}: keys must be strictly increasing and values finite")
            hit, miss, cmin, cmax, thr = (float(v) for v in f["sensor"])
            bounds = f["bounds"] if "bounds" in f else np.full((2, 3), np.nan)
            grid = cls(float(f["resolution"]), bounds=None if np.isnan(bounds).all() else bounds,
                       sensor=SensorModel(hit, miss, cmin, cmax, thr), backend=backend, device=device)
        if grid._box is not None:
            grid._box.set_contents(keys, values)
        if grid._blocks is not None:
            grid._blocks.set_contents(keys, values)
        grid._keys, grid._values = keys.copy(), values.copy()
        return grid

    def to_octree(self):
        """A ``pyoctomap.OcTree`` holding the same voxels and log-odds (and this sensor model)."""
        import pyoctomap

        tree = pyoctomap.OcTree(self.resolution)
        s = self.sensor
        tree.setProbHit(s.prob_hit)
        tree.setProbMiss(s.prob_miss)
        tree.setClampingThresMin(s.clamping_min)
        tree.setClampingThresMax(s.clamping_max)
        tree.setOccupancyThres(s.occupancy_threshold)
        self._view()
        centres = raycast.key_to_coord(raycast.unpack(self._keys), self.resolution)
        for c, v in zip(centres, self._values):
            tree.updateNode(c, float(v), True)  # a new node starts at 0: its value becomes v
        tree.updateInnerOccupancy()
        return tree

    def export_bt(self, path) -> None:
        """OctoMap's binary ``.bt`` file (occupied / free only, as that format stores)."""
        if not self.to_octree().writeBinary(str(path)):
            raise OSError(f"could not write {path}")

    def to_open3d(self, occupied_only: bool = True):
        """An ``open3d.geometry.PointCloud`` of voxel centres (occupied ones by default), for viewing."""
        import open3d as o3d

        pts = self.occupied_voxels() if occupied_only else self.known_voxels()[0]
        return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(pts, np.float64)))

    def slice_image(self, z: float) -> tuple[np.ndarray, tuple[float, float]]:
        """The horizontal layer of voxels containing height ``z``: a uint8 (rows = y, cols = x)
        image, 0 occupied, 255 free, 128 unknown, and the (x, y) of its first pixel's centre."""
        if not (isinstance(z, (int, float)) and math.isfinite(z)):
            raise ValueError(f"z must be a finite height in metres, got {z!r}")
        self._view()
        k = raycast.unpack(self._keys)
        kz = int(raycast.coord_to_key(np.array([0.0, 0.0, z]), self.resolution)[0][2])
        layer = k[:, 2] == kz
        if not layer.any():
            raise ValueError(f"no known voxel at z = {z} m")
        kl, vl = k[layer], self._values[layer]
        x0, y0 = kl[:, 0].min(), kl[:, 1].min()
        img = np.full((kl[:, 1].max() - y0 + 1, kl[:, 0].max() - x0 + 1), 128, np.uint8)
        img[kl[:, 1] - y0, kl[:, 0] - x0] = np.where(vl > self.sensor.threshold, 0, 255)
        origin = raycast.key_to_coord(np.array([[x0, y0, kz]]), self.resolution)[0]
        return img, (float(origin[0]), float(origin[1]))

    def save_slice_png(self, path, z: float, scale: int = 4) -> None:
        """:meth:`slice_image` as a PNG, each voxel ``scale`` pixels, y up."""
        import cv2

        img, _ = self.slice_image(z)
        big = np.kron(np.flipud(img), np.ones((scale, scale), np.uint8))
        if not cv2.imwrite(str(path), big):
            raise OSError(f"could not write {path}")

    def keys(self) -> tuple[np.ndarray, np.ndarray]:
        """(packed keys, log-odds), sorted by key: the map's contents for exact comparisons."""
        self._view()
        return self._keys.copy(), self._values.copy()


def points_from_depth(depth: np.ndarray, intrinsics: np.ndarray, pose: np.ndarray | None = None, *,
                      depth_scale: float = 1000.0, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) of a depth image and the camera centre (3,).

    Args:
        depth: (H, W) uint16 or float depth; 0 or non-finite means no reading.
        intrinsics: 3x3 pinhole matrix (fx, fy, cx, cy used).
        pose: 4x4 camera-to-world (identity when None).
        depth_scale: stored units per metre (1000 for millimetres).
        stride: take every stride-th pixel in both directions.
    """
    d = np.asarray(depth)
    if d.ndim != 2 or d.size == 0:
        raise ValueError(f"depth must be a non-empty 2-D image, got shape {d.shape}")
    if d.dtype.kind not in "uif":
        raise TypeError(f"depth must be an integer or float image, got {d.dtype}")
    K = np.asarray(intrinsics, np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"intrinsics must be a finite 3x3 matrix with positive focal lengths, got shape {K.shape}")
    T = np.eye(4) if pose is None else np.asarray(pose, np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"pose must be a finite 4x4 matrix, got shape {T.shape}")
    if not (isinstance(depth_scale, (int, float)) and depth_scale > 0):
        raise ValueError(f"depth_scale must be positive, got {depth_scale!r}")
    stride = check_count("stride", stride)
    v, u = np.mgrid[0 : d.shape[0] : stride, 0 : d.shape[1] : stride]
    z = d[::stride, ::stride].astype(np.float64) / depth_scale
    ok = np.isfinite(z) & (z > 0)
    x = (u[ok] - K[0, 2]) * z[ok] / K[0, 0]
    y = (v[ok] - K[1, 2]) * z[ok] / K[1, 1]
    cam = np.stack([x, y, z[ok]], axis=1)
    return cam @ T[:3, :3].T + T[:3, 3], T[:3, 3].copy()
