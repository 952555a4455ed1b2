import json
import subprocess
import sys

import pytest

from hpec.stereo.data import data_dir

pytest.importorskip("pyoctomap")


def hpec(*args):
    return subprocess.run([sys.executable, "-m", "hpec.cli", *args], capture_output=True, text=True, timeout=600)


def test_bench_ogrid_rows(tmp_path):
    if not (data_dir() / "octomap" / "scan.dat.bz2").is_file():
        pytest.skip("no OctoMap scan")
    out = tmp_path / "rows.json"
    r = hpec("bench", "ogrid", "--scene", "scan", "--resolution", "0.2", "--backend", "taichi", "--repeats", "1",
             "--min-time", "0", "--warmup", "0", "--json", str(out))
    assert r.returncode == 0, r.stderr
    rows = json.loads(out.read_text())
    for impl in ("hpec_sparse", "hpec_dense"):
        ours = {x["metric"]: x for x in rows if x["impl"] == impl}
        assert {"ms_median", "mpoints_per_s", "voxel_agreement", "memory_bytes", "speedup_vs_octomap",
                "speedup_vs_octomap_discretize"} <= set(ours), impl
        assert ours["voxel_agreement"]["value"] == 100.0, impl
        assert 0 <= ours["scratch_bytes"]["value"] < ours["memory_bytes"]["value"], impl
    assert {x["metric"]: x["value"] for x in rows if x["impl"] == "hpec_dense"}["scratch_bytes"] == 0
    assert {x["impl"] for x in rows} == {"octomap", "octomap_discretize", "hpec_sparse", "hpec_dense"}


@pytest.mark.parametrize("args, match", [
    (["bench", "ogrid", "--resolution", "0"], "--resolution must be a positive"),
    (["bench", "ogrid", "--backend", "all"], "pick --backend"),
])
def test_bench_ogrid_errors(args, match):
    r = hpec(*args)
    assert r.returncode == 1 and match in r.stderr
