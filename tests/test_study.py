"""The trade study: catalogue validation, roofline arithmetic, and `hpec study` end to end."""

import csv
import json
import math

import numpy as np
import pytest
import yaml

from hpec.cli import main
from hpec.kernels._cost import Cost
from hpec.profiles.catalogue import BASES, CATALOGUE_DIR, load_catalogue, load_processor
from hpec.profiles.roofline import Machine, predict


def test_catalogue_has_twenty_sourced_processors():
    cat = load_catalogue()
    assert len(cat) >= 20
    groups = {p.group for p in cat}
    assert {"thesis 2009", "space", "embedded today", "server today"} <= groups
    for p in cat:
        for name, f in p.figures.items():
            assert f.basis in BASES and f.source.strip(), (p.key, name)
            assert (f.value is None) == (f.basis == "unknown"), (p.key, name)
    keys = {p.key for p in cat}
    assert {"via_c7_1ghz", "atom_z530", "omap3530", "tesla_c1060", "rad750", "jetson_orin_nano", "h100_sxm",
            "h200"} <= keys


@pytest.mark.parametrize("edit, msg", [
    (lambda d: d["tdp"].pop("source"), "exactly value, unit, basis and source"),
    (lambda d: d["tdp"].update(basis="guess"), "basis must be one of"),
    (lambda d: d["tdp"].update(value=-3), "positive finite"),
    (lambda d: d["tdp"].update(basis="unknown"), "unknown figure has value null"),
    (lambda d: d["memory_bandwidth"].update(unit="MB/s"), "must be in GB/s"),
    (lambda d: d.update({"class": "ASIC"}), "class must be one of"),
    (lambda d: d.pop("peak_fp32"), "missing peak_fp32"),
])
def test_catalogue_rejects_malformed_files(tmp_path, edit, msg):
    d = yaml.safe_load((CATALOGUE_DIR / "h200.yaml").read_text())
    edit(d)
    p = tmp_path / "x.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ValueError, match=msg):
        load_processor(p)


def test_unknown_processor_key():
    with pytest.raises(ValueError, match="unknown processor"):
        load_catalogue(["not_a_chip"])


def test_roofline_arithmetic():
    m = Machine("m", fp32_gflops=100.0, int32_gops=None, bandwidth_gbs=10.0)
    # 1e9 flops at 100 GFLOP/s = 10 ms, plus 1e9 int ops at the assumed 50 GOP/s = 20 ms; 1e8 B at 10 GB/s = 10 ms
    p = predict(Cost(ops={"fma": 5e8, "int_add": 1e9}, bytes_min=int(1e8)), m)
    assert math.isclose(p.seconds, 0.030) and p.bound == "compute" and p.int_assumed
    p = predict(Cost(ops={"fadd": 1e6}, bytes_min=int(1e9)), m)
    assert math.isclose(p.seconds, 0.1) and p.bound == "memory" and not p.int_assumed
    p = predict(Cost(ops={"fadd": 1}, bytes_min=1), Machine("x", 1.0, None, None))
    assert p.seconds is None and "bandwidth" in p.bound
    # int16 lanes: at int16_lanes x the int32 rate where the machine says so (SIMD CPUs), else alike
    simd = Machine("s", fp32_gflops=100.0, int32_gops=None, bandwidth_gbs=1e6, int16_lanes=2.0)
    c16, c32 = Cost(ops={"i16_add": 1e9, "i16_min": 1e9}), Cost(ops={"int_add": 1e9, "int_min": 1e9})
    assert math.isclose(predict(c16, simd).seconds, 0.020) and math.isclose(predict(c32, simd).seconds, 0.040)
    assert math.isclose(predict(c16, m).seconds, predict(c32, m).seconds)
    assert c16.int_ops == c32.int_ops  # the same operations counted, only their rate differs


def test_sgm_vec_layout_counts_int16_lanes():
    """The CPU "vec" aggregation walks int16 lanes (S too where every sum fits): the same
    operation count as the line layout, as i16_ ops; the other layouts count int32 ops."""
    from hpec.kernels.sgm.cost import sgm_cost
    from hpec.kernels.sgm.params import SGMParams

    vec, line = (sgm_cost(480, 640, 128, SGMParams(), a)["aggregate"] for a in ("vec", "line"))
    assert vec.int_ops == line.int_ops and set(vec.ops) == {"i16_add", "i16_min"}
    assert set(line.ops) == {"int_add", "int_min"}
    wide = sgm_cost(480, 640, 128, SGMParams(cost="ad", p2=4000), "vec")["aggregate"]  # sums past int16: int32 S
    assert wide.ops["int_add"] == 8 * 480 * 640 * 128 and wide.int_ops == line.int_ops


def test_calibration_leaves_the_row_out():
    from hpec.profiles.study import calibrate

    rows = [{"machine": "m", "backend": "b", "workload": w, "measured_ms": meas, "predicted_ms": 1.0,
             "measured_over_predicted": meas} for w, meas in (("a", 2.0), ("b", 4.0), ("c", 3.0), ("d", 10.0))]
    rows.append({"machine": "m", "backend": "other", "workload": "a", "measured_ms": 5.0, "predicted_ms": 1.0,
                 "measured_over_predicted": 5.0})
    calibrate(rows)
    # "a": median of b, c, d = 4 -> 4 ms against 2 measured; "d": median of a, b, c = 3
    assert rows[0]["calibrated_ms"] == 4.0 and rows[0]["calibrated_error_pct"] == 100.0
    assert rows[3]["calibrated_ms"] == 3.0 and rows[3]["calibrated_error_pct"] == -70.0
    assert rows[4]["calibrated_ms"] is None  # no other workload on that backend


def test_energy_table_from_nvml_rows():
    """NVML rows (as studies/gpu_energy.py writes them) become measured energy per frame beside the
    model (power x the run's mean time), and replace the model in the comparison row of the same
    case and commit only."""
    from hpec.profiles.study import NVML_BASIS, energy_table, use_measured_energy

    base = {"device_name": "GPU X", "backend": "warp", "commit": "abc", "kernel": "stereo", "impl": "hpec_sgm8",
            "workload": "euroc 640x480 D=128", "basis": NVML_BASIS}
    rows = [{**base, "metric": m, "value": v} for m, v in
            (("energy_per_frame", 0.5), ("ms_mean", 2.0), ("average_power", 250.0), ("frames", 1500))]
    rows.append({"device_name": "GPU X", "backend": "warp", "commit": "abc", "kernel": "gpu", "impl": "idle",
                 "workload": "sleep 3 s", "metric": "idle_power", "value": 70.0})
    rows.append({"device_name": "GPU X", "backend": "taichi", "commit": "abc", "kernel": "gpu", "impl": "idle",
                 "workload": "sleep 3 s", "metric": "idle_power", "value": 130.0})  # the other backend's run
    rows.append({**base, "impl": "threshold_ccl", "kernel": "fiducial", "metric": "ms_mean", "value": 1.0})  # no energy row
    tab = energy_table(rows, {"GPU X": Machine("GPU X", 1.0, 1.0, 1.0, 700.0, "test", False)})
    assert len(tab) == 1
    e = tab[0]
    assert e["workload"] == "stereo_sgm8" and e["energy_mj_per_frame"] == 0.5 and e["idle_power_w"] == 70.0
    assert e["modelled_mj_per_frame"] == 1400.0 and e["modelled_over_measured"] == 2800.0  # 700 W x 2 ms
    comp = [{"machine": "GPU X", "backend": "warp", "workload": "stereo_sgm8", "impl": "hpec_sgm8", "commit": c,
             "energy_mj_per_frame": 1400.0, "energy_basis": "modelled"} for c in ("abc", "def")]
    use_measured_energy(comp, tab)
    assert comp[0]["energy_mj_per_frame"] == 0.5 and comp[0]["energy_basis"] == NVML_BASIS
    assert comp[1]["energy_mj_per_frame"] == 1400.0 and comp[1]["energy_basis"] == "modelled"
    # the occupancy case: the study's 5 cm, 5.6 m frame by its params, or (gpu_energy.py's rows
    # before it wrote params) by its workload alone; another range is another workload
    occ = {**base, "kernel": "ogrid_insert", "impl": "hpec_dense_resident", "workload": "synthetic 307200 points"}
    for params, want in ((None, "ogrid_insert"), ('{"max_range": 5.6, "resolution": 0.05}', "ogrid_insert"),
                         ('{"max_range": 3.0, "resolution": 0.05}', None)):
        got = energy_table([{**occ, "metric": "energy_per_frame", "value": 0.1, "params": params}], {})
        assert got[0]["workload"] == (want or "ogrid_insert hpec_dense_resident")


def test_sgm_rows_are_modelled_in_the_layout_they_ran():
    """An SGM row is predicted from the cost model of its recorded layout (lanes: each path's
    costs apart, a third of the line layout's bytes); a row without one gets the line model and
    says so; catalogued GPUs are predicted in the lanes layout when asked."""
    from hpec.profiles.study import comparison_table, prediction_table, sgm_workload_cost, workload_costs

    costs = workload_costs()
    line, lanes = sgm_workload_cost("stereo_sgm8"), sgm_workload_cost("stereo_sgm8", "lanes")
    assert lanes.bytes_min < 0.4 * line.bytes_min and costs["stereo_sgm8"].bytes_min == line.bytes_min
    m = Machine("GPU X", 60000.0, 30000.0, 3000.0, 700.0, "test", False)
    base = {"device_name": "GPU X", "backend": "warp", "commit": "abc", "kernel": "stereo", "impl": "hpec_sgm8",
            "workload": "euroc 640x480 D=128", "metric": "ms_median", "value": 2.0, "repeats": 10}
    rows = [{**base, "params": json.dumps({"aggregation": "auto", "layout": "lanes"})},
            {**base, "params": json.dumps({"aggregation": "shfl"})},
            {**base, "backend": "taichi", "params": json.dumps({"aggregation": "auto", "layout": "tile"})},
            {**base, "backend": "taichi", "params": json.dumps({"aggregation": "auto"})}]
    comp = comparison_table(rows, costs, {"GPU X": m})
    assert [r["cost_model"] for r in comp] == ["lanes", "lanes", "line", "line (layout not recorded)"]
    assert [r["bytes_min"] for r in comp] == [lanes.bytes_min] * 2 + [line.bytes_min] * 2
    assert comp[0]["predicted_ms"] < comp[2]["predicted_ms"]
    pred = prediction_table({"stereo_sgm8": line, "stereo_bm": costs["stereo_bm"]}, {"gpu": m, "cpu": m}, "catalogue",
                            {"gpu": "lanes"})
    by = {(r["workload"], r["key"]): r for r in pred}
    assert by["stereo_sgm8", "gpu"]["bytes_min"] == lanes.bytes_min and by["stereo_sgm8", "gpu"]["cost_model"] == "lanes"
    assert by["stereo_sgm8", "cpu"]["bytes_min"] == line.bytes_min and by["stereo_sgm8", "cpu"]["cost_model"] == "line"
    assert by["stereo_bm", "gpu"]["cost_model"] == ""


def test_cpu_vec_rows_are_modelled_in_the_vec_layout():
    """Taichi's CPU SGM and BM rows (layout "vec") get the vec cost models: the same operations,
    int16 S for SGM, no volumes for BM."""
    from hpec.profiles.study import bm_workload_cost, comparison_table, sgm_workload_cost, workload_costs

    costs = workload_costs()
    m = Machine("CPU X", 100.0, 100.0, 20.0, 65.0, "test", False)
    base = {"device_name": "CPU X", "backend": "taichi", "commit": "abc", "kernel": "stereo",
            "workload": "euroc 640x480 D=128", "metric": "ms_median", "value": 100.0, "repeats": 10}
    rows = [{**base, "impl": "hpec_sgm8", "params": json.dumps({"layout": "vec"})},
            {**base, "impl": "hpec_bm", "params": json.dumps({"layout": "vec"})},
            {**base, "impl": "hpec_bm", "backend": "warp", "params": json.dumps({})}]
    comp = comparison_table(rows, costs, {"CPU X": m})
    assert [r["cost_model"] for r in comp] == ["vec", "vec", ""]
    assert comp[0]["bytes_min"] == sgm_workload_cost("stereo_sgm8", "vec").bytes_min < costs["stereo_sgm8"].bytes_min
    assert comp[1]["bytes_min"] == bm_workload_cost("vec").bytes_min < comp[2]["bytes_min"] == costs["stereo_bm"].bytes_min


def test_study_end_to_end(tmp_path, capsys):
    assert main(["study", "--quick", "--kernels", "stream,peak,fiducial", "--backends", "numpy", "--merge",
                 "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "fps_per_w" in out and "wrote" in out
    (d,) = tmp_path.glob("study-*")
    for f in ("README.md", "measurements.csv", "measurements.parquet", "processors.md", "processors.csv",
              "predictions.md", "predictions.csv", "measured_vs_predicted.md", "measured_vs_predicted.csv",
              "fps_per_watt_sgm8.png", "gflops_per_watt_by_year.png"):
        assert (d / f).stat().st_size > 0, f
    rows = list(csv.DictReader(open(d / "measured_vs_predicted.csv")))
    # the tracked frame in the window around the target and over the whole frame (numpy) and in
    # the marker windows (compiled), each against its own cost model
    assert [(r["workload"], r["backend"]) for r in rows] == [("fiducial_frame_roi", "numpy"), ("fiducial_frame_full", "numpy"),
                                                             ("fiducial_frame", "warp")]
    assert all(r["bound"] in ("compute", "memory") and float(r["predicted_ms"]) > 0 for r in rows)
    pred = list(csv.DictReader(open(d / "predictions.csv")))
    sgm = [r for r in pred if r["workload"] == "stereo_sgm8" and r["predicted_ms"]]
    assert len(sgm) >= 15 and all(float(r["predicted_ms"]) > 0 for r in sgm)
    fid = [r for r in pred if r["workload"] == "fiducial_frame" and r["predicted_ms"]]
    assert len(fid) == len(sgm) and all(float(r["predicted_ms"]) > 0 for r in fid)
    assert "modelled" in (d / "README.md").read_text()


def test_study_bad_options(capsys):
    assert main(["study", "--kernels", "nope"]) == 1
    assert "kernels must be among" in capsys.readouterr().err
    assert main(["study", "--processors", "not_a_chip", "--merge"]) == 1
    assert "unknown processor" in capsys.readouterr().err
    assert main(["study", "--backends", "cobol"]) == 1
    assert main(["study", "--merge", "no/such/file.json", "--kernels", "stream", "--quick"]) == 1
    assert "no such results file" in capsys.readouterr().err


def test_merge_passes_over_profiles_and_rejects_what_is_not_rows(tmp_path):
    """A results folder's *.json: the GPU session's memory and localiser profiles are passed
    over by name (as *_info.json); any other file that is not benchmark rows is an error naming
    it, not a crash deep in the tables (the H100 folder of 2026-12-15 broke `hpec study`)."""
    import json

    from hpec.profiles.study import merged_rows

    row = {"kernel": "stereo", "impl": "hpec_sgm8", "metric": "ms_median", "value": 1.0}
    (tmp_path / "stereo_warp.json").write_text(json.dumps([row]))
    (tmp_path / "memory_warp.json").write_text(json.dumps([{"case": "stereo_sgm8", "plan_bytes": 1}]))
    (tmp_path / "localise_profile_warp.json").write_text(json.dumps({"register_ms_median": 3.5}))
    (tmp_path / "plan_profile_warp.json").write_text(json.dumps({"plan_ms_median": 30.0}))
    assert merged_rows([str(tmp_path / "*.json")]) == [row]
    (tmp_path / "other.json").write_text(json.dumps({"register_ms_median": 3.5}))
    with pytest.raises(ValueError, match="other.json: not benchmark rows"):
        merged_rows([str(tmp_path / "*.json")])


def test_merge_renames_cpu_rows_measured_on_another_host(tmp_path):
    """A GPU machine's CPU shares this VM's model name and host name; its CPU rows (OctoMap, the
    fiducial bench) must not join this machine's empirical roofline or comparison rows: they are
    renamed from the machine description beside the file, and GPU rows and files without one
    keep their names."""
    import json

    from hpec import system
    from hpec.profiles.study import merged_rows

    cpu = {"kernel": "fiducial", "impl": "frame", "metric": "ms_median", "value": 2.5, "device": "cpu",
           "device_name": system.cpu_model()}
    gpu = {**cpu, "device": "cuda:0", "device_name": "GPU X"}
    d = tmp_path / "gpu"
    d.mkdir()
    (d / "fiducial_warp.json").write_text(json.dumps([cpu, gpu]))
    host = {"cpu_model": system.cpu_model(), "cpu_threads": system.cpu_threads() + 14}
    (d / "gpu_info.json").write_text(json.dumps({"host": host, "cuda": {"devices": ["GPU X"]}}))
    got = merged_rows([str(d / "*.json")])
    assert [r["device_name"] for r in got] == [f"{system.cpu_model()} ({system.cpu_threads() + 14} threads, host of GPU X)",
                                              "GPU X"]
    # the same machine kind, or no description: names kept
    (d / "gpu_info.json").write_text(json.dumps({"host": {**host, "cpu_threads": system.cpu_threads()}}))
    assert [r["device_name"] for r in merged_rows([str(d / "*.json")])] == [system.cpu_model(), "GPU X"]
    (d / "gpu_info.json").unlink()
    assert [r["device_name"] for r in merged_rows([str(d / "*.json")])] == [system.cpu_model(), "GPU X"]


def test_cpu_rows_use_the_ceilings_of_their_thread_count():
    """A one-thread kernel (numpy, Warp CPU) on a 2-thread machine is set against the ceilings
    measured with one thread; a row whose thread count has no ceilings keeps the machine's best."""
    from hpec.profiles.study import comparison_table, thread_machines, workload_costs

    cpu = {"device": "cpu", "device_name": "CPU X", "backend": "numpy", "commit": "abc", "repeats": 3}
    rows = [{**cpu, "kernel": "peak_fma", "metric": "throughput", "value": 10.0, "threads": 1},
            {**cpu, "kernel": "peak_fma", "metric": "throughput", "value": 20.0, "threads": 2},
            {**cpu, "kernel": "stream_triad", "metric": "bandwidth", "value": 8.0, "threads": 1},
            {**cpu, "kernel": "stream_triad", "metric": "bandwidth", "value": 12.0, "threads": 2},
            {**cpu, "kernel": "fiducial", "impl": "frame", "backend": "warp", "workload": "w", "metric": "ms_median",
             "value": 0.5, "threads": 1},
            {**cpu, "kernel": "fiducial", "impl": "frame_full_search", "workload": "w", "metric": "ms_median",
             "value": 3.0, "threads": 4}]
    whole = Machine("CPU X", 20.0, None, 12.0, None, "FP32 peak: measured; int32 peak: FP32/2 assumed", True)
    by = thread_machines(rows, {"CPU X": whole})
    assert set(by) == {("CPU X", 1), ("CPU X", 2)} and by["CPU X", 1].fp32_gflops == 10.0
    comp = comparison_table(rows, workload_costs(), {"CPU X": whole}, by)
    one, four = comp
    assert one["workload"] == "fiducial_frame" and one["threads"] == 1 and "1 thread" in one["roofline_basis"]
    assert four["workload"] == "fiducial_frame_full" and four["roofline_basis"] == whole.basis
    # half the peak: the one-thread prediction of a compute-bound frame is twice the machine's
    alone = comparison_table(rows, workload_costs(), {"CPU X": whole})[0]
    assert one["predicted_ms"] == pytest.approx(2 * alone["predicted_ms"])


def test_merge_rejects_an_unreadable_machine_description(tmp_path):
    """A results file whose machine description cannot be read stops the merge, naming both,
    rather than its CPU rows passing for this machine's."""
    import json

    from hpec.profiles.study import merged_rows

    (tmp_path / "fiducial_warp.json").write_text(json.dumps([{"kernel": "fiducial", "metric": "ms_median",
                                                                "value": 1.0, "device": "cpu"}]))
    (tmp_path / "gpu_info.json").write_text("{not json")
    with pytest.raises(ValueError, match="fiducial_warp.json: its machine description gpu_info.json cannot be read"):
        merged_rows([str(tmp_path / "*.json")])


def test_one_lane_cpu_code_is_set_against_the_scalar_ceiling():
    """The occupancy insertion (a ray a thread) on a CPU is predicted at its backend's one-lane FMA
    ceiling; a vec-layout stereo row keeps the vector ceiling, and without a scalar ceiling the
    insertion keeps the thread count's best."""
    from hpec.profiles.study import comparison_table, thread_machines, workload_costs

    cpu = {"device": "cpu", "device_name": "CPU X", "backend": "taichi", "commit": "abc", "repeats": 3, "threads": 2}
    peaks = [{**cpu, "kernel": "peak_fma", "metric": "throughput", "value": 10.0, "params": {"layout": "scalar"}},
             {**cpu, "kernel": "peak_fma", "metric": "throughput", "value": 30.0, "params": {"layout": "vec"}},
             {**cpu, "kernel": "stream_triad", "metric": "bandwidth", "value": 12.0}]
    og = {**cpu, "kernel": "ogrid_insert", "impl": "hpec_dense", "workload": "synthetic 307200 points",
          "metric": "ms_median", "value": 50.0, "params": {"max_range": 5.6, "resolution": 0.05}}
    bm = {**cpu, "kernel": "stereo", "impl": "hpec_bm", "workload": "euroc 640x480 D=128", "metric": "ms_median",
          "value": 30.0, "params": {"layout": "vec"}}
    whole = Machine("CPU X", 30.0, None, 12.0, None, "FP32 peak: measured; int32 peak: FP32/2 assumed", True)
    rows = peaks + [og, bm]
    by = thread_machines(rows, {"CPU X": whole})
    assert by["CPU X", 2, "taichi", "scalar"].fp32_gflops == 10.0 and by["CPU X", 2].fp32_gflops == 30.0
    o, b = comparison_table(rows, workload_costs(), {"CPU X": whole}, by)
    assert "one-lane" in o["roofline_basis"] and "one-lane" not in b["roofline_basis"]
    no_scalar = [peaks[1], peaks[2], og]
    o2 = comparison_table(no_scalar, workload_costs(), {"CPU X": whole}, thread_machines(no_scalar, {"CPU X": whole}))[0]
    assert "one-lane" not in o2["roofline_basis"]
    assert o["predicted_ms"] == pytest.approx(3 * o2["predicted_ms"], rel=1e-9)  # compute-bound: a third the peak


def test_plan_bytes_counts_pinned_warp_arrays_as_host():
    from hpec.profiles.memory import plan_bytes

    class FakeWarpArray:  # the attributes plan_bytes reads of a wp.array
        def __init__(self, capacity, pinned):
            self.capacity, self.pinned = capacity, pinned

    FakeWarpArray.__module__ = "warp._src.types"

    class Plan:
        pass

    Plan.__module__ = "hpec.kernels.fake"
    p = Plan()
    p.buffers = [FakeWarpArray(400, False), FakeWarpArray(64, True)]
    p.host = np.zeros(10)
    p.again = p.buffers[0]  # counted once
    assert plan_bytes(p) == {"device": 400, "host": 64 + 80}
