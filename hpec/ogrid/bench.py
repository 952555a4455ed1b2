"""Benchmark cases for `hpec bench ogrid`: one frame inserted into a fresh map by the project
and, in the same run, by OctoMap (pyoctomap's ``insertPointCloud``, discretize off and on, as
ANCHORS.md times it), each scored against OctoMap's map of the same frame."""

from __future__ import annotations

import numpy as np

from hpec import backends, system
from hpec.bench import Case, Work
from hpec.kernels._bench import versions_for
from hpec.kernels._checks import finite_rows
from hpec.kernels import raycast
from hpec.kernels.raycast import TREE_MAX, pack
from hpec.ogrid import OccupancyGrid


def octomap_keys(tree, res: float) -> tuple[np.ndarray, np.ndarray]:
    """(sorted packed keys, log-odds) of every voxel of an OcTree, pruned leaves expanded."""
    keys, values = [np.empty(0, np.int64)], [np.empty(0, np.float32)]
    for leaf in tree.begin_leafs():
        c, s = np.array(leaf.getCoordinate(), np.float64), leaf.getSize()
        n = int(round(s / res))
        k0 = np.floor((c - s / 2) / res + 0.5).astype(np.int64) + TREE_MAX
        g = np.stack(np.meshgrid(*[np.arange(k0[i], k0[i] + n) for i in range(3)], indexing="ij"), -1).reshape(-1, 3)
        keys.append(pack(g))
        values.append(np.full(g.shape[0], leaf.current_node.getLogOdds(), np.float32))
    k, v = np.concatenate(keys), np.concatenate(values)
    order = np.argsort(k)
    return k[order], v[order]


def agreement(keys, values, ref_keys, ref_values, threshold: float = 0.0) -> float:
    """Percent of the union of known voxels present in both maps with the same occupied/free
    state and log-odds within 1e-4."""
    union = np.union1d(keys, ref_keys)
    if union.size == 0:
        return 100.0
    common, ia, ib = np.intersect1d(keys, ref_keys, assume_unique=True, return_indices=True)
    same = ((values[ia] > threshold) == (ref_values[ib] > threshold)) & (np.abs(values[ia] - ref_values[ib]) <= 1e-4)
    return 100.0 * float(same.sum()) / union.size


LAYOUTS = ("sparse", "dense", "both")


def cases(points, origin, *, res: float, max_range: float, backend: str, device: str, workload: str,
          layout: str = "both") -> list[Case]:
    """OctoMap (discretize off, on) and the project's map: ``layout`` sparse (no bounds), dense
    (a box around the scan, see :func:`scan_bounds`) or both; on a GPU also the dense insertion
    of device-resident points."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    import pyoctomap

    pts = np.ascontiguousarray(points, np.float64)
    o = np.asarray(origin, np.float64)
    ref_tree = pyoctomap.OcTree(res)
    ref_tree.insertPointCloud(pts, o, max_range=max_range, lazy_eval=False, discretize=False)
    ref = octomap_keys(ref_tree, res)
    mpoints = [Work("mpoints_per_s", pts.shape[0] / 1e6, "Mpoints/s")]
    params = {"resolution": res, "max_range": max_range, "points": int(pts.shape[0])}
    out = []
    for disc in (False, True):
        def run(state, disc=disc):
            state["tree"] = pyoctomap.OcTree(res)
            state["tree"].insertPointCloud(pts, o, max_range=max_range, lazy_eval=False, discretize=disc)

        def score(tree, disc=disc):
            k, v = octomap_keys(tree, res)
            return {"voxel_agreement": (agreement(k, v, *ref), "%"), "memory_bytes": (float(tree.memoryUsage()), "B")}

        label = "octomap_discretize" if disc else "octomap"
        out.append(Case(kernel="ogrid_insert", impl=label, backend="octomap", device="cpu", device_name=system.cpu_model(),
                        workload=workload, prepare=lambda: {}, run=run, fetch=lambda st: st["tree"], score=score,
                        work=mpoints, params={**params, "discretize": disc}, threads=1,
                        versions=system.package_versions(("numpy", "pyoctomap")), anchor=True, label=label))
    rt = backends.get_runtime(backend, device)
    common = dict(kernel="ogrid_insert", backend=rt.backend, device=rt.device, device_name=rt.device_name,
                  workload=workload, sync=rt.synchronize, work=mpoints, threads=rt.threads,
                  versions=versions_for(rt.backend), init_s=rt.init_s)

    def score_ours(grid):
        k, v = grid.keys()
        return {"voxel_agreement": (agreement(k, v, *ref), "%"), "memory_bytes": (float(grid.memory_bytes()), "B"),
                "scratch_bytes": (float(grid.scratch_bytes()), "B")}  # the part of memory_bytes that is scan scratch

    if layout in ("sparse", "both"):
        def fresh_sparse():
            g = OccupancyGrid(res, backend=backend, device=device)
            g.insert_point_cloud(pts, o, max_range=max_range)
            return g

        # As the dense case: the map persists between frames; scored on a fresh map of one frame.
        # The block map's scan window (its memory is in memory_bytes): the points' box, or on a
        # GPU origin +- max_range (hpec.kernels.raycast.BlockMap)
        if rt.backend == "numpy":
            kind = "host-merged sorted keys"
        else:
            window = raycast.BlockMap.window_for(raycast.BlockMap.default_window(rt.is_cuda), res, max_range)
            kind = "block-sparse, 8^3 blocks on the device, scan window " + \
                ("origin +- max_range" if window == "range" else "the points' box")
        out.append(Case(impl="hpec_sparse", prepare=lambda: {"grid": fresh_sparse()},
                        run=lambda st: st["grid"].insert_point_cloud(pts, o, max_range=max_range),
                        fetch=lambda st: fresh_sparse(), score=score_ours,
                        params={**params, "discretize": False, "layout": f"sparse ({kind}), API call (host points, "
                                "report read)", **rt.notes}, label="hpec_sparse", **common))
        if rt.is_cuda:
            # The API call with the points already on the device: one read a scan (the touched
            # blocks and the counts).
            def prepare_sparse_device():
                g = fresh_sparse()
                return {"grid": g, "points": g._blocks.upload(finite_rows(pts)[0])}

            out.append(Case(impl="hpec_sparse_device", prepare=prepare_sparse_device,
                            run=lambda st: st["grid"].insert_point_cloud(st["points"], o, max_range=max_range),
                            fetch=lambda st: fresh_sparse(), score=score_ours,
                            params={**params, "discretize": False, "layout": f"sparse ({kind}), API call with device "
                                    "points (report read)", **rt.notes}, label="hpec_sparse_device", **common))
    if layout in ("dense", "both"):
        bounds = scan_bounds(pts, o, res, max_range)

        def fresh():  # one frame into an empty map: what is scored against OctoMap's map of that frame
            g = OccupancyGrid(res, bounds=bounds, backend=backend, device=device)
            g.insert_point_cloud(pts, o, max_range=max_range)
            return g

        def prepare_dense():
            g = OccupancyGrid(res, bounds=bounds, backend=backend, device=device)
            return {"grid": g, "points": g._box.upload(finite_rows(pts)[0])}

        dense = {**params, "discretize": False, "bounds": np.asarray(bounds).tolist(), **rt.notes}
        # The API call: host points in, report out (waits for the device); the map persists
        # between frames, as in a mapping run.
        out.append(Case(impl="hpec_dense", prepare=prepare_dense,
                        run=lambda st: st["grid"].insert_point_cloud(pts, o, max_range=max_range),
                        fetch=lambda st: fresh(), score=score_ours,
                        params={**dense, "layout": "dense box, API call (host points, report read)"},
                        label="hpec_dense", **common))
        if rt.is_cuda:
            # The API call with the points already on the device (a GPU depth or stereo stage's
            # output): no host check or upload; the report is read back.
            out.append(Case(impl="hpec_dense_device", prepare=prepare_dense,
                            run=lambda st: st["grid"].insert_point_cloud(st["points"], o, max_range=max_range),
                            fetch=lambda st: fresh(), score=score_ours,
                            params={**dense, "layout": "dense box, API call with device points (report read)"},
                            label="hpec_dense_device", **common))
            # Points already on the device, no report read (nothing waits for the device).
            out.append(Case(impl="hpec_dense_resident", prepare=prepare_dense,
                            run=lambda st: st["grid"]._box.insert(st["points"], o, res, float(max_range),
                                                                  st["grid"].sensor, report=False),
                            fetch=lambda st: fresh(), score=score_ours,
                            params={**dense, "layout": "dense box, device-resident points, no report"},
                            label="hpec_dense_resident", **common))
    return out


def scan_bounds(points, origin, res: float, max_range: float) -> np.ndarray:
    """A box holding every voxel a scan can touch: origin +- max_range, or the points' extent."""
    o = np.asarray(origin, np.float64)
    if max_range > 0:
        return np.stack([o - max_range - res, o + max_range + res])
    p = np.asarray(points, np.float64)
    p = finite_rows(p)[0]
    return np.stack([np.minimum(p.min(axis=0), o) - res, np.maximum(p.max(axis=0), o) + res])
