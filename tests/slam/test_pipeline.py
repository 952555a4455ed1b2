"""hpec slam on the real RGB-D frames: localised frames, diverged frames kept out of the map, outputs."""

import csv
import json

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
    assert rows[0]["plan"] == "ok" and all(r["plan"] == "" for r in rows[1:])  # plans on frame 0 only
    assert "last plan: ok" in text


def test_bounded_map_gives_the_same_trajectory(tmp_path, shared_data):
    # with every ray inside the box, the dense device map is the sparse map voxel for voxel
    from hpec.slam import pipeline

    src = shared_data("rgbd_3dmatch")
    runs = [pipeline.run(src, tmp_path / str(b), pipeline.SlamParams(backend="taichi", bounds=b), write=False)
            for b in (None, "auto")]
    assert runs[0]["localised"] == runs[1]["localised"] == 2
    for (t0, T0), (t1, T1) in zip(runs[0]["trajectory"], runs[1]["trajectory"], strict=True):
        assert t0 == t1
        np.testing.assert_array_equal(T1, T0)
    p0, p1 = runs[0]["path"], runs[1]["path"]  # the plan's state grid from device masks equals the host view's
    assert p0["status"] == p1["status"] == "ok" and p0["cost"] == p1["cost"]
    np.testing.assert_array_equal(p1["points"], p0["points"])


def test_slam_bad_input(tmp_path, capsys):
    assert main(["slam", str(tmp_path), "-o", str(tmp_path / "o")]) == 1
    assert "neither a EuRoC folder" in capsys.readouterr().err
    assert main(["slam", str(tmp_path), "-o", str(tmp_path / "o"), "--bounds", "1,2,3"]) == 1
    assert "bounds must be" in capsys.readouterr().err
    assert main(["slam", str(tmp_path), "-o", str(tmp_path / "o"), "--goal", "1,2"]) == 1
    assert "--goal must be x,y,z" in capsys.readouterr().err
    assert main(["slam", str(tmp_path), "-o", str(tmp_path / "o"), "--step-tol", "0"]) == 1
    assert "step_tol must be a number in (0, 0.01)" in capsys.readouterr().err
    assert main(["slam", str(tmp_path), "-o", str(tmp_path / "o"), "--field-radius", "5"]) == 1
    assert "field_radius must be None (exact) or a whole number of voxels >= 9" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # argparse: usage and a one-line error, exit 2
        main(["slam", str(tmp_path), "-o", str(tmp_path / "o"), "--field-radius", "wide"])
    assert e.value.code == 2 and "'exact' or a whole number of voxels, got 'wide'" in capsys.readouterr().err


def _euroc_copy(src, dst, frames=3):
    """A EuRoC folder with the first ``frames`` stereo pairs of ``src`` (calibration, IMU)."""
    import shutil

    for cam in ("cam0", "cam1"):
        (dst / "mav0" / cam / "data").mkdir(parents=True)
        shutil.copy(src / "mav0" / cam / "sensor.yaml", dst / "mav0" / cam / "sensor.yaml")
        names = sorted((src / "mav0" / cam / "data").glob("*.png"))[:frames]
        for f in names:
            shutil.copy(f, dst / "mav0" / cam / "data" / f.name)
        (dst / "mav0" / cam / "data.csv").write_text("#timestamp [ns],filename\n"
                                                     + "".join(f"{f.stem},{f.name}\n" for f in names))
    shutil.copytree(src / "mav0" / "imu0", dst / "mav0" / "imu0")
    return sorted((dst / "mav0" / "cam0" / "data").glob("*.png"))


def test_euroc_bad_frames(tmp_path, capsys, shared_data):
    """Missing calibration and mismatched sizes stop with one clear line; an all-black pair gives
    no points and leaves the map as it was; a goal inside an obstacle is a plan status."""
    import cv2

    from hpec.ogrid import OccupancyGrid

    src = shared_data("euroc_v1_01")
    ok = tmp_path / "ok"
    _euroc_copy(src, ok, frames=2)
    assert main(["slam", str(ok), "-o", str(tmp_path / "o1"), "--backend", "taichi"]) == 0
    capsys.readouterr()
    ref = OccupancyGrid.load(tmp_path / "o1" / "map.npz")

    black = tmp_path / "black"
    left = _euroc_copy(src, black, frames=3)
    for cam in ("cam0", "cam1"):  # the third pair all black: no valid disparity
        p = black / "mav0" / cam / "data" / left[2].name
        cv2.imwrite(str(p), np.zeros_like(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)))
    occ = ref.occupied_voxels()
    goal = ",".join(f"{v:.4f}" for v in occ[len(occ) // 2])  # an occupied voxel's centre
    for planner in ("host", "device"):  # A*, and the wavefront on the (CPU) device
        o2 = tmp_path / f"o2{planner}"
        assert main(["slam", str(black), "-o", str(o2), "--backend", "taichi", f"--goal={goal}",
                     "--plan-every", "1", "--plan", planner]) == 0
        capsys.readouterr()
        rows = list(csv.DictReader(open(o2 / "frames.csv")))
        assert rows[2]["status"] == "no points" and rows[2]["plan"] == "", rows
        # after frame 1 the map is ref's, so the goal's voxel is occupied (inflated: a wall)
        assert rows[1]["plan"].startswith("no path") and "lies in a wall" in rows[1]["plan"], rows
        after = OccupancyGrid.load(o2 / "map.npz")
        assert np.array_equal(np.sort(after.occupied_voxels(), axis=0), np.sort(occ, axis=0))

    bad = tmp_path / "size"
    left = _euroc_copy(src, bad, frames=2)
    p = bad / "mav0" / "cam1" / "data" / left[1].name
    cv2.imwrite(str(p), cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)[:-8])
    assert main(["slam", str(bad), "-o", str(tmp_path / "o3"), "--backend", "taichi"]) == 1
    assert "sizes differ" in capsys.readouterr().err

    (bad / "mav0" / "cam1" / "sensor.yaml").unlink()
    assert main(["slam", str(bad), "-o", str(tmp_path / "o4"), "--backend", "taichi"]) == 1
    err = capsys.readouterr().err
    assert "sensor.yaml" in err and len(err.strip().splitlines()) == 1, err


def test_slam_params_checked():
    from hpec.slam.pipeline import SlamParams

    with pytest.raises(ValueError, match="paths must be 4 or 8"):
        SlamParams(paths=6)
    with pytest.raises(ValueError, match="positive"):
        SlamParams(resolution=0)
    with pytest.raises(ValueError, match="positive integers"):
        SlamParams(plan_every=0)
    with pytest.raises(ValueError, match="bounds"):
        SlamParams(bounds=(0, 0, 0, 1, -1, 1))
    with pytest.raises(ValueError, match="prefetch must be None or an integer"):
        SlamParams(prefetch=-1)
    assert SlamParams(prefetch=0).prefetch_frames == 0 and 2 <= SlamParams().prefetch_frames <= 8
    with pytest.raises(ValueError, match="device_rectify must be"):
        SlamParams(device_rectify="yes")
    for bad in (0, -1e-4, 0.5, True, "1e-4", float("nan")):
        with pytest.raises(ValueError, match="step_tol must be"):
            SlamParams(step_tol=bad)
    assert SlamParams(backend="warp", device="cuda").rectify_on_device
    assert not SlamParams(backend="warp", device="cpu").rectify_on_device
    assert not SlamParams(backend="taichi", device="cuda", device_rectify=False).rectify_on_device


def test_prefetched_frames_in_order(tmp_path, shared_data):
    """Frames decoded ahead by threads come in order, equal to frames read in the loop; an
    unreadable frame raises when its turn comes, after the frames before it."""
    from hpec.slam.pipeline import decoded_frames, open_source

    root = tmp_path / "e"
    left = _euroc_copy(shared_data("euroc_v1_01"), root, frames=5)
    src = open_source(root)
    plain = list(decoded_frames(src, 0))
    for k in (1, 2, 8):
        got = list(decoded_frames(src, k))
        assert [g[:2] for g in got] == [p[:2] for p in plain]
        assert all(np.array_equal(a, b) for g, p in zip(got, plain) for a, b in zip(g[2], p[2]))
    (root / "mav0" / "cam1" / "data" / left[3].name).write_bytes(b"not a png")
    seen = []
    with pytest.raises(ValueError, match="frame 3: unreadable pair"):
        for n, _, _ in decoded_frames(src, 2):
            seen.append(n)
    assert seen == [0, 1, 2]


def test_device_rectification_gives_the_same_trajectory(tmp_path, shared_data, accel_target):
    """Stereo frames rectified on the backend's device (bit for bit OpenCV's remap) straight into
    the stereo plan give the same trajectory and frames as host rectification; numpy refuses it."""
    from hpec.slam.pipeline import SlamParams, run

    root = tmp_path / "e"
    _euroc_copy(shared_data("euroc_v1_01"), root, frames=3)
    got = {}
    for on in (False, True):
        p = SlamParams(backend=accel_target.backend, device=accel_target.device, device_rectify=on, paths=4)
        r = run(root, tmp_path / f"o{on}", p, write=False)
        got[on] = r
    assert [row["status"] for row in got[True]["rows"]] == [row["status"] for row in got[False]["rows"]]
    assert [row["points"] for row in got[True]["rows"]] == [row["points"] for row in got[False]["rows"]]
    for (ta, Ta), (tb, Tb) in zip(got[True]["trajectory"], got[False]["trajectory"]):
        assert ta == tb and np.array_equal(Ta, Tb)
    for on in (False, True):  # the same range check on either path
        p = SlamParams(backend=accel_target.backend, device=accel_target.device, device_rectify=on, num_disparities=5000)
        with pytest.raises(ValueError, match="num_disparities must be < image width"):
            run(root, tmp_path / f"bad{on}", p, write=False)
    with pytest.raises(ValueError, match="device_rectify needs"):
        SlamParams(backend="numpy", device_rectify=True)


def test_device_search_gives_the_trajectory_of_the_host_search(tmp_path, shared_data, accel_target):
    """The localiser's search on the device (the CUDA default) against the host loop in the
    pipeline: the same frames localised, poses to rounding."""
    from hpec.slam.pipeline import SlamParams, run

    root = tmp_path / "e"
    _euroc_copy(shared_data("euroc_v1_01"), root, frames=4)
    got = {}
    for on in (False, True):
        p = SlamParams(backend=accel_target.backend, device=accel_target.device, device_search=on, paths=4)
        assert p.search_on_device is on
        got[on] = run(root, tmp_path / f"o{on}", p, write=False)
    assert [row["status"] for row in got[True]["rows"]] == [row["status"] for row in got[False]["rows"]]
    assert got[True]["localised"] == got[False]["localised"] >= 2
    for (ta, Ta), (tb, Tb) in zip(got[True]["trajectory"], got[False]["trajectory"], strict=True):
        assert ta == tb
        np.testing.assert_allclose(Ta, Tb, rtol=0, atol=1e-9)


@pytest.mark.parametrize("flag, prop", [("device_rectify", "rectify_on_device"), ("device_search", "search_on_device"),
                                        ("device_plan", "plan_on_device")])
def test_device_choices(flag, prop):
    """hpec slam's --rectify / --search / --plan: True, False or None (on the device on CUDA
    only; the search on Taichi's CPU too); numpy refuses the device (the plan's cost equals A*'s: tests/slam/test_plan.py)."""
    from hpec.slam.pipeline import SlamParams

    with pytest.raises(ValueError, match=f"{flag} needs"):
        SlamParams(backend="numpy", **{flag: True})
    with pytest.raises(ValueError, match=f"{flag} must be"):
        SlamParams(**{flag: "yes"})
    assert getattr(SlamParams(backend="warp", device="cuda"), prop)
    assert getattr(SlamParams(backend="taichi", device="cuda:0"), prop)
    # None on a CPU: the host, but for Taichi's search (its device search is the faster there)
    assert getattr(SlamParams(backend="taichi", device="cpu"), prop) == (flag == "device_search")
    assert not getattr(SlamParams(backend="warp", device="cpu"), prop)
    assert not getattr(SlamParams(backend="warp", device="cuda", **{flag: False}), prop)
    assert getattr(SlamParams(backend="warp", device="cpu", **{flag: True}), prop)


def test_pipeline_rows_count_the_planning_in_the_mean(shared_data):
    """bench slam --pipeline's rows: per-stage medians, and the frame total's mean and the
    end-to-end rate over every frame (planning frames included), consistent with each other."""
    from hpec.slam.bench import pipeline_rows

    rows = {(r["impl"], r["metric"]): r for r in pipeline_rows(shared_data("rgbd_3dmatch"), "taichi", "cpu")}
    mean, rate = rows[("total", "ms_mean")], rows[("end_to_end", "frames_per_s")]
    assert mean["repeats"] == rate["repeats"] == 5
    assert rate["value"] == pytest.approx(1e3 / mean["value"], rel=1e-12)
    frames = json.loads(mean["params"])["frames_ms"]  # the timed run's frame totals, kept
    assert len(frames) == 5 and np.mean(frames) == pytest.approx(mean["value"], abs=1e-3)
    stages = json.loads(mean["params"])["stages_ms"]  # each stage's time a frame, the frames' totals their sums
    assert {"points", "localise", "integrate", "field", "plan"} <= set(stages) and all(len(v) == 5 for v in stages.values())
    assert np.allclose([sum(v[i] for v in stages.values()) for i in range(5)], frames, atol=0.01)
    assert rows[("plan", "ms_median")]["repeats"] == 1  # planned on frame 0 only (plan_every 5)
    assert mean["value"] > 0 and rows[("total", "ms_median")]["value"] > 0
    assert rows[("frames", "localised")]["value"] == 2
    assert rows[("total", "ms_mean_first_run")]["repeats"] == 5  # the warm-up run, reported beside
    assert rows[("setup", "ms")]["value"] > 0


def test_stereo_ahead_gives_the_trajectory_of_the_pairs_in_turn(tmp_path, shared_data, accel_target):
    """The next pair matched while this frame is localised and mapped (two stereo plans in turn;
    on a second CUDA stream for Warp on CUDA, in order here): the same frames, points and poses,
    bit for bit, as each pair matched in its own frame; the run reports which it did."""
    from hpec.slam.pipeline import SlamParams, run

    root = tmp_path / "e"
    _euroc_copy(shared_data("euroc_v1_01"), root, frames=4)
    got = {}
    for on in (False, True):
        p = SlamParams(backend=accel_target.backend, device=accel_target.device, device_rectify=True,
                       stereo_ahead=on, paths=4, plan_every=2)
        got[on] = run(root, tmp_path / f"o{on}", p, write=False)
        cuda_warp = accel_target.backend == "warp" and accel_target.device.startswith("cuda")
        assert got[on]["stereo_ahead"] is on and got[on]["concurrent"] is (on and cuda_warp) and got[on]["wall_s"] > 0
    assert got[True]["rows"] == got[False]["rows"]
    assert got[True]["localised"] >= 2
    for (ta, Ta), (tb, Tb) in zip(got[True]["trajectory"], got[False]["trajectory"], strict=True):
        assert ta == tb and np.array_equal(Ta, Tb)
    assert got[True]["path"]["status"] == "ok" and np.array_equal(got[True]["path"]["points"], got[False]["path"]["points"])
    assert all(t["stereo"] > 0 for t in got[True]["timing"][:3])  # each row but the last: the next pair queued


def test_stereo_ahead_choices():
    """stereo_ahead: on for Warp on CUDA unless turned off, off elsewhere unless asked; it needs
    device rectification."""
    from hpec.slam.pipeline import SlamParams

    assert SlamParams(backend="warp", device="cuda").match_ahead
    assert not SlamParams(backend="warp", device="cuda", stereo_ahead=False).match_ahead
    assert not SlamParams(backend="warp", device="cuda", device_rectify=False).match_ahead
    assert not SlamParams(backend="taichi", device="cuda").match_ahead
    assert SlamParams(backend="warp", device="cuda", stereo_ahead=True).match_ahead
    assert not SlamParams(backend="warp", device="cpu", device_rectify=True).match_ahead
    assert SlamParams(backend="taichi", device="cpu", device_rectify=True, stereo_ahead=True).match_ahead
    with pytest.raises(ValueError, match="stereo_ahead needs device rectification"):
        SlamParams(backend="warp", device="cpu", stereo_ahead=True)
    with pytest.raises(ValueError, match="stereo_ahead needs the taichi or warp"):
        SlamParams(backend="numpy", stereo_ahead=True)
    with pytest.raises(ValueError, match="stereo_ahead must be"):
        SlamParams(stereo_ahead="yes")


def test_stereo_ahead_bad_pair_raises_after_the_frame_before(tmp_path, shared_data, accel_target):
    """A pair that cannot be read stops the run after the frames before it, with ahead on as off."""
    import cv2

    from hpec.slam.pipeline import SlamParams, run

    root = tmp_path / "e"
    left = _euroc_copy(shared_data("euroc_v1_01"), root, frames=3)
    p = root / "mav0" / "cam1" / "data" / left[2].name
    cv2.imwrite(str(p), cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)[:-8])
    done = {}
    for on in (False, True):
        seen = []
        params = SlamParams(backend=accel_target.backend, device=accel_target.device, device_rectify=True,
                            stereo_ahead=on, paths=4)
        with pytest.raises(ValueError, match="sizes differ"):
            run(root, tmp_path / f"o{on}", params, progress=lambda i, n, s: seen.append(i), write=False)
        done[on] = seen
    assert done[True] == done[False] == [1, 2]


def test_truncated_field_gives_the_trajectory_of_the_exact_one(tmp_path, shared_data, target):
    """The pipeline's field truncated past the localiser's cutoff (an option) against the exact
    transform: the same frames, points and poses bit for bit, the bounded map on the device and
    the unbounded one."""
    from hpec.slam.pipeline import SlamParams, run

    root = tmp_path / "e"
    _euroc_copy(shared_data("euroc_v1_01"), root, frames=4)
    for bounds in ((None, "auto") if target.backend != "numpy" else (None,)):
        got = {}
        for radius in (None, 9):  # 9: the least the localiser's cutoff allows
            p = SlamParams(backend=target.backend, device=target.device, paths=4, bounds=bounds, field_radius=radius)
            got[radius] = run(root, tmp_path / f"o{radius}{bounds}", p, write=False)
        assert [r["status"] for r in got[9]["rows"]] == [r["status"] for r in got[None]["rows"]]
        assert sum(r["status"] == "converged" for r in got[None]["rows"]) >= 2
        for (ta, Ta), (tb, Tb) in zip(got[9]["trajectory"], got[None]["trajectory"]):
            assert ta == tb and np.array_equal(Ta, Tb)


def test_field_radius_checked():
    from hpec.slam.localise import DistanceField, register
    from hpec.slam.pipeline import SlamParams

    assert SlamParams().field_radius is None and SlamParams(field_radius=12).field_radius == 12
    for bad in (8, 0, True, "9", 2.5, "auto"):
        with pytest.raises(ValueError, match="field_radius must be"):
            SlamParams(field_radius=bad)
    # a field truncated too near for the localiser's cutoff is refused, naming the radius it needs
    rng = np.random.default_rng(0)
    occ = rng.uniform(-0.5, 0.5, (200, 3))
    f = DistanceField.from_points(occ, 0.05, radius=5)
    with pytest.raises(ValueError, match=r"truncated at 5 voxels; a cutoff of 0.3 m .* needs radius >= 9"):
        register(occ[:50], f, np.eye(4))
    assert register(occ[:50], DistanceField.from_points(occ, 0.05, radius=9), np.eye(4)).status in (
        "converged", "max_iterations")
