"""Benchmark cases for `hpec bench ogrid`: one frame inserted into a fresh map by the project
and, in the same run, by OctoMap (pyoctomap's ``insertPointCloud``, discretize off and on, as
ANCHORS.md times it), each scored against OctoMap's map of the same frame."""

from __future__ import annotations

import numpy as np

from hpec import backends, system
from hpec.bench import Case, Work
from hpec.kernels._bench import versions_for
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


def cases(points, origin, *, res: float, max_range: float, backend: str, device: str, workload: str) -> list[Case]:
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

    def run_ours(state):
        state["grid"] = OccupancyGrid(res, backend=backend, device=device)
        state["grid"].insert_point_cloud(pts, o, max_range=max_range)

    def score_ours(grid):
        k, v = grid.keys()
        return {"voxel_agreement": (agreement(k, v, *ref), "%"), "memory_bytes": (float(grid.memory_bytes()), "B")}

    out.append(Case(kernel="ogrid_insert", impl="hpec", backend=rt.backend, device=rt.device, device_name=rt.device_name,
                    workload=workload, prepare=lambda: {}, run=run_ours, sync=rt.synchronize, fetch=lambda st: st["grid"],
                    score=score_ours, work=mpoints, params={**params, "discretize": False, **rt.notes},
                    threads=rt.threads, versions=versions_for(rt.backend), init_s=rt.init_s, label=rt.backend))
    return out
