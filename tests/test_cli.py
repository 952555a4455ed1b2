import json
import subprocess
import sys

import pytest

from hpec import backends


def hpec(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "hpec.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_info_json_lists_targets():
    r = hpec("info", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    t = {(x["backend"], x["device"]): x for x in d["targets"]}
    for b in ("numpy", "taichi", "warp"):
        assert t[(b, "cpu")]["available"] is True, t[(b, "cpu")]
    assert t[("taichi", "cpu")]["threads"] >= 1 and t[("warp", "cpu")]["threads"] == 1
    if not backends.cuda_driver().available:
        for b in ("taichi", "warp"):
            assert t[(b, "cuda")]["available"] is False
            assert "no CUDA driver" in t[(b, "cuda")]["reason"]
    assert d["host"]["cpu_model"] and d["host"]["cpu_threads"] >= 1
    assert d["versions"]["taichi"] == "1.7.4" and d["versions"]["warp-lang"]


def test_info_table():
    r = hpec("info")
    assert r.returncode == 0, r.stderr
    assert "| taichi | cpu | yes |" in r.stdout and "versions:" in r.stdout


@pytest.mark.parametrize("backend", ["numpy", "taichi", "warp"])
@pytest.mark.parametrize("kernel, extra, metric, unit", [
    ("stream", ["--size", "100000"], "bandwidth", "GB/s"),
    ("peak", ["--size", "2048", "--iterations", "16"], "throughput", "GFLOP/s"),
])
def test_bench_writes_rows(tmp_path, backend, kernel, extra, metric, unit):
    out = tmp_path / "out.json"
    r = hpec("bench", kernel, "--backend", backend, "--device", "cpu", *extra,
             "--repeats", "3", "--min-time", "0", "--json", str(out))
    assert r.returncode == 0, r.stderr
    rows = json.loads(out.read_text())
    mine = [x for x in rows if x["backend"] == backend and x["metric"] == metric]
    # Taichi's FMA peak also as SSE vectors (impl hpec_vec), each with its ratio to numpy
    impls = ["hpec", "hpec_vec"] if (kernel, backend) == ("peak", "taichi") else ["hpec"]
    assert sorted(x["impl"] for x in mine) == impls
    assert all(x["unit"] == unit and x["value"] > 0 for x in mine)
    if backend != "numpy":
        assert [x["metric"] for x in rows if x["backend"] == backend].count("speedup_vs_numpy") == len(impls)
    assert f"| {metric} |" in r.stdout


def test_bench_csv_and_parquet(tmp_path):
    r = hpec("bench", "stream", "--backend", "numpy", "--size", "1000", "--repeats", "2", "--min-time", "0",
             "--csv", str(tmp_path / "o.csv"), "--parquet", str(tmp_path / "o.parquet"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o.csv").stat().st_size > 0 and (tmp_path / "o.parquet").stat().st_size > 0


@pytest.mark.parametrize("args, match", [
    (["bench", "stream", "--device", "tpu"], "device must be 'cpu', 'cuda' or 'cuda:N', got 'tpu'"),
    (["bench", "stream", "--backend", "numpy", "--size", "10", "--json", "/proc/hpec-nope/x.json"], "cannot write results to"),
    (["bench", "stream", "--backend", "numpy", "--size", "10", "--csv", "/"], "is a directory"),
    (["bench", "slam", "--pipeline-bounds", "box"], "--pipeline-bounds must be 'auto'"),
])
def test_errors_are_one_line_with_nonzero_exit(args, match):
    r = hpec(*args)
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hpec: error: ") and match in lines[0]


def test_cuda_without_driver_is_an_error_not_a_fallback():
    if backends.cuda_driver().available:
        pytest.skip("this machine has a CUDA driver")
    r = hpec("bench", "stream", "--backend", "warp", "--device", "cuda", "--size", "10")
    assert r.returncode == 1 and "no CUDA driver" in r.stderr and r.stdout == ""


@pytest.mark.parametrize("kernel", ["stream", "peak"])
def test_numpy_on_a_gpu_is_refused_not_run_on_the_cpu(kernel):
    r = hpec("bench", kernel, "--backend", "numpy", "--device", "cuda", "--size", "16")
    assert r.returncode == 1 and "numpy runs on the CPU only" in r.stderr and r.stdout == ""


@pytest.mark.parametrize("args", [["bench", "stream", "--size", "0"], ["bench", "peak", "--repeats", "x"],
                                  ["bench", "stream", "--min-time", "inf"], ["bench", "nope"]])
def test_bad_arguments_exit_nonzero(args):
    r = hpec(*args)
    assert r.returncode == 2 and "error" in r.stderr


def test_format_follows_the_option_not_the_suffix(tmp_path):
    out = tmp_path / "rows.txt"
    r = hpec("bench", "stream", "--backend", "numpy", "--size", "100", "--repeats", "1", "--min-time", "0", "--json", str(out))
    assert r.returncode == 0, r.stderr
    assert isinstance(json.loads(out.read_text()), list)
