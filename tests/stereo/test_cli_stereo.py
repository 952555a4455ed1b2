import json
import subprocess
import sys

import numpy as np
import pytest

from hpec import stereo
from hpec.stereo import io
from hpec.stereo.data import data_dir


def hpec(*args):
    return subprocess.run([sys.executable, "-m", "hpec.cli", *args], capture_output=True, text=True, timeout=600)


def _tsukuba():
    folder = data_dir() / "middlebury" / "tsukuba"
    if not folder.is_dir():
        pytest.skip(f"no Middlebury data in {folder}")
    return folder / "im3.png", folder / "im4.png"


def test_stereo_writes_pfm_png16_and_preview(tmp_path):
    left, right = _tsukuba()
    r = hpec("stereo", str(left), str(right), "-o", str(tmp_path / "out"), "--num-disparities", "16", "--paths", "4")
    assert r.returncode == 0, r.stderr
    disp = io.read_pfm(tmp_path / "out" / "disparity.pfm")
    want = stereo.match(io.read_image(left), io.read_image(right), num_disparities=16, params=stereo.SGMParams(paths=4))
    np.testing.assert_array_equal(disp, want)
    import cv2

    png = cv2.imread(str(tmp_path / "out" / "disparity16.png"), cv2.IMREAD_UNCHANGED)
    assert png.dtype == np.uint16
    np.testing.assert_array_equal(png, np.nan_to_num(want * 16, nan=0).round().astype(np.uint16))
    assert (tmp_path / "out" / "preview.png").stat().st_size > 0


def test_pfm_round_trip(tmp_path, rng):
    d = rng.random((7, 9)).astype(np.float32)
    d[2, 3] = np.nan
    io.write_pfm(tmp_path / "d.pfm", d)
    np.testing.assert_array_equal(io.read_pfm(tmp_path / "d.pfm"), d)


@pytest.mark.parametrize("args, match", [
    (["stereo", "missing.png", "missing.png", "-o", "/tmp/x"], "image not found: missing.png"),
    (["stereo", "README.md", "README.md", "-o", "/tmp/x"], "cannot decode image README.md"),
])
def test_stereo_errors_are_one_line(args, match):
    r = hpec(*args)
    assert r.returncode == 1 and r.stderr.strip().count("\n") == 0 and match in r.stderr


def test_stereo_bad_census_option(tmp_path):
    left, right = _tsukuba()
    r = hpec("stereo", str(left), str(right), "-o", str(tmp_path), "--census", "8x7")
    assert r.returncode == 1 and "census_width must be an odd integer" in r.stderr


def test_bench_stereo_rows(tmp_path):
    _tsukuba()
    out = tmp_path / "rows.json"
    r = hpec("bench", "stereo", "--scene", "tsukuba", "--backend", "numpy", "--paths", "4", "--num-disparities", "16",
             "--repeats", "1", "--min-time", "0", "--warmup", "0", "--json", str(out))
    assert r.returncode == 0, r.stderr
    rows = json.loads(out.read_text())
    impls = {x["impl"] for x in rows}
    assert impls == {"opencv_bm", "opencv_sgbm_hh", "opencv_sgbm", "opencv_sgbm_3way", "hpec_sgm4"}
    for impl in impls:
        metrics = {x["metric"] for x in rows if x["impl"] == impl}
        assert {"ms_median", "bad2_total", "bad2_valid", "density", "avgerr"} <= metrics
    ours = {x["metric"] for x in rows if x["impl"] == "hpec_sgm4"}
    assert {f"speedup_vs_{i}" for i in impls - {"hpec_sgm4"}} <= ours
