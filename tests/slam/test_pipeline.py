"""hpec slam on the real RGB-D frames: localised frames, diverged frames kept out of the map, outputs."""

import csv

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hpec.cli import main


def test_rgbd_pipeline(tmp_path, capsys, shared_data):
    from hpec.slam.bench import pose_errors

    src = shared_data("rgbd_3dmatch")
    out = tmp_path / "slam"
    assert main(["slam", str(src), "-o", str(out), "--backend", "numpy"]) == 0
    text = capsys.readouterr().out
    assert "| localise |" in text and "2 localised, 2 diverged" in text
    rows = list(csv.DictReader(open(out / "frames.csv")))
    assert rows[0]["status"] == "first frame"
    assert all(r["status"] in ("converged", "max_iterations") for r in rows[1:3])
    assert [r["status"] for r in rows][3:] == ["diverged", "diverged"]  # frames 116 and 422: far from the map
    tum = np.loadtxt(out / "trajectory.tum")
    assert tum.shape == (3, 8)  # diverged frames are not in the trajectory (nor in the map)
    for row, f in zip(tum[1:], (1, 2)):
        T = np.eye(4)
        T[:3, 3], T[:3, :3] = row[1:4], Rotation.from_quat(row[4:8]).as_matrix()
        et, er = pose_errors(T, np.loadtxt(src / "seq-01" / f"frame-{f:06d}.pose.txt"))
        assert et < 0.03 and er < 1.0, (f, et, er)
    for name in ("map.npz", "map_occupied.ply", "timing.csv", "map.png"):
        assert (out / name).stat().st_size > 0
    assert rows[-1]["plan"] == "ok"


def test_slam_bad_input(tmp_path, capsys):
    assert main(["slam", str(tmp_path), "-o", str(tmp_path / "o")]) == 1
    assert "neither a EuRoC folder" in capsys.readouterr().err
    assert main(["slam", str(tmp_path), "-o", str(tmp_path / "o"), "--goal", "1,2"]) == 1
    assert "--goal must be x,y,z" in capsys.readouterr().err
