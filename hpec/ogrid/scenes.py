"""Point clouds for the occupancy benchmark: ANCHORS.md's synthetic room, OctoMap's laser scan
and a 3DMatch RGB-D frame."""

from __future__ import annotations

import bz2

import numpy as np

from hpec.stereo.data import data_dir

SCENES = ("synthetic", "scan", "3dmatch")


def synthetic_room(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """ANCHORS.md's frame: a 640x480 pinhole (f 525, c 319.5/239.5) at the origin looking along
    +z into a box room x = +-2, y = +-1.5, z = 5 m; sigma 5 mm noise; 307,200 points."""
    v, u = np.mgrid[0:480, 0:640]
    dx, dy = (u - 319.5) / 525.0, (v - 239.5) / 525.0
    t = np.full(dx.shape, 5.0)
    with np.errstate(divide="ignore"):
        for axis, lim in ((dx, 2.0), (dy, 1.5)):
            t = np.minimum(t, np.where(axis != 0, lim / np.abs(axis), np.inf))
    pts = np.stack([dx * t, dy * t, t], -1).reshape(-1, 3)
    return pts + np.random.default_rng(seed).normal(0, 0.005, pts.shape), np.zeros(3)


def load_scene(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 3) float64, sensor origin (3,)) of a benchmark scene."""
    import cv2

    from hpec.ogrid import points_from_depth

    if name == "synthetic":
        return synthetic_room()
    if name == "scan":
        path = data_dir() / "octomap" / "scan.dat.bz2"
        if not path.is_file():
            raise FileNotFoundError(f"OctoMap scan not found: {path} (set HPEC_DATA)")
        return np.loadtxt(bz2.open(path, "rt")), np.zeros(3)  # the file records no origin
    if name == "3dmatch":
        folder = data_dir() / "rgbd_3dmatch"
        depth_path = folder / "seq-01" / "frame-000000.depth.png"
        if not depth_path.is_file():
            raise FileNotFoundError(f"3DMatch frame not found: {depth_path} (set HPEC_DATA)")
        K = np.loadtxt(folder / "camera-intrinsics.txt")
        pose = np.loadtxt(folder / "seq-01" / "frame-000000.pose.txt")
        return points_from_depth(cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED), K, pose)
    raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {name!r}")
