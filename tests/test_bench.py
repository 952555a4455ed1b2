import json

import numpy as np
import pytest

from hpec import bench


class FakeClock:
    """Time advances only when a fake kernel runs, so every figure is known exactly."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def make_case(name, clock, seconds, log, *, anchor=False, result=1.0, check=None, work=()):
    def run(state):
        log.append(name)
        clock.now += seconds[min(len([x for x in log if x == name]) - 1, len(seconds) - 1)]

    return bench.Case(
        kernel="k",
        impl="hpec",
        backend=name,
        device="cpu",
        device_name="test cpu",
        workload="w",
        prepare=lambda: {"state": name},
        run=run,
        fetch=lambda s: result,
        check=check,
        work=work,
        anchor=anchor,
        label=name,
        threads=1,
        params={"p": 1},
    )


def test_interleaved_rows_and_speedup_from_the_harness():
    clock, log = FakeClock(), []
    a = make_case("a", clock, [0.004], log, anchor=True)
    b = make_case("b", clock, [0.001], log, work=[bench.Work("bandwidth", 0.012, "GB/s")])
    rows = bench.measure([a, b], bench.Settings(repeats=3, min_time=0, warmup=1, sample_time=0), clock=clock)
    # first call, warm-up and one calibration run per case, then rounds interleaved A B A B A B.
    assert log == ["a"] * 3 + ["b"] * 3 + ["a", "b"] * 3
    by = {(r["backend"], r["metric"]): r for r in rows}
    assert set(rows[0]) == set(bench.COLUMNS)
    assert by[("a", "ms_median")]["value"] == pytest.approx(4.0) and by[("a", "ms_median")]["repeats"] == 3
    assert by[("b", "ms_median")]["value"] == pytest.approx(1.0)
    assert by[("b", "first_call_time")]["value"] == pytest.approx(0.001)
    assert by[("b", "bandwidth")]["value"] == pytest.approx(12.0) and by[("b", "bandwidth")]["unit"] == "GB/s"
    assert by[("b", "speedup_vs_a")]["value"] == pytest.approx(4.0)
    assert ("a", "speedup_vs_a") not in by
    assert json.loads(by[("b", "ms_median")]["params"]) == {"p": 1, "runs_per_sample": 1}


def test_statistics_median_min_max_iqr():
    clock, log = FakeClock(), []
    times = [0.001, 0.002, 0.003, 0.004, 0.010]
    # First call, warm-up and calibration take the first three entries; samples see the rest.
    c = make_case("c", clock, [0.5, 0.5, 0.5] + times, log)
    rows = bench.measure([c], bench.Settings(repeats=5, min_time=0, warmup=1, sample_time=0), clock=clock)
    t = next(r for r in rows if r["metric"] == "ms_median")
    assert t["value"] == pytest.approx(3.0)
    assert t["min"] == pytest.approx(1.0) and t["max"] == pytest.approx(10.0)
    assert t["iqr"] == pytest.approx(np.percentile(times, 75) * 1e3 - np.percentile(times, 25) * 1e3)


def test_min_time_extends_the_run():
    clock, log = FakeClock(), []
    c = make_case("c", clock, [0.002], log)
    rows = bench.measure([c], bench.Settings(repeats=2, min_time=0.0099, warmup=0, sample_time=0), clock=clock)
    assert next(r for r in rows if r["metric"] == "ms_median")["repeats"] == 5


def test_fast_runs_are_batched_into_samples():
    # 1 ms runs and 5 ms samples: 5 runs a sample, one sync each, the time divided back out.
    clock, log = FakeClock(), []
    syncs = []
    c = make_case("c", clock, [0.001], log)
    c.sync = lambda: syncs.append(len(log))
    rows = bench.measure([c], bench.Settings(repeats=3, min_time=0, warmup=0, sample_time=0.005), clock=clock)
    t = next(r for r in rows if r["metric"] == "ms_median")
    assert t["value"] == pytest.approx(1.0) and t["repeats"] == 3
    assert json.loads(t["params"])["runs_per_sample"] == 5
    assert len(log) == 2 + 3 * 5
    assert syncs[-3:] == [7, 12, 17]


def test_min_time_counts_all_cases_together():
    # A slow anchor beside a fast case: 3 rounds of 0.1 + 0.001 s pass 0.25 s, so the loop
    # stops at 3 rounds rather than running until the fast case alone has 0.25 s.
    clock, log = FakeClock(), []
    a = make_case("a", clock, [0.1], log, anchor=True)
    b = make_case("b", clock, [0.001], log)
    rows = bench.measure([a, b], bench.Settings(repeats=1, min_time=0.25, warmup=0, sample_time=0), clock=clock)
    assert {r["repeats"] for r in rows if r["metric"] == "ms_median"} == {3}


def test_failed_check_reports_no_rows():
    clock, log = FakeClock(), []

    def check(result):
        assert result == 2.0, "wrong answer"

    c = make_case("c", clock, [0.001], log, check=check)
    with pytest.raises(bench.CheckFailed, match="c on cpu: result check failed: wrong answer"):
        bench.measure([c], bench.Settings(repeats=1, min_time=0, warmup=0), clock=clock)


def test_bad_case_sets_are_rejected():
    clock, log = FakeClock(), []
    with pytest.raises(ValueError, match="at least one case"):
        bench.measure([])
    with pytest.raises(ValueError, match="case names must be unique"):
        bench.measure([make_case("a", clock, [0.001], log), make_case("a", clock, [0.001], log)])


@pytest.mark.parametrize(
    "kw, match",
    [({"repeats": 0}, "repeats must be"), ({"min_time": -1}, "min_time must be"), ({"warmup": -1}, "warmup must be"),
     ({"min_time": float("nan")}, "min_time must be"), ({"repeats": 5, "max_repeats": 2}, "max_repeats"),
     ({"sample_time": -0.1}, "sample_time must be"), ({"max_runs_per_sample": 0}, "max_runs_per_sample")],
)
def test_settings_are_checked(kw, match):
    with pytest.raises(ValueError, match=match):
        bench.Settings(**kw)


@pytest.mark.parametrize("suffix", [".json", ".csv", ".parquet"])
def test_rows_round_trip(tmp_path, suffix):
    clock, log = FakeClock(), []
    rows = bench.measure(
        [make_case("a", clock, [0.002], log, anchor=True), make_case("b", clock, [0.001], log)],
        bench.Settings(repeats=2, min_time=0, warmup=0),
        clock=clock,
    )
    path = bench.write_rows(rows, tmp_path / f"out{suffix}")
    back = bench.read_rows(path)
    assert len(back) == len(rows)
    sp = [r for r in back if r["metric"] == "speedup_vs_a"]
    assert len(sp) == 1 and sp[0]["value"] == pytest.approx(2.0)
    assert list(back[0].keys()) == list(bench.COLUMNS)


def test_results_file_suffix_is_checked(tmp_path):
    with pytest.raises(ValueError, match=r"must end in .json, .csv or .parquet, got 'out.txt'"):
        bench.write_rows([], tmp_path / "out.txt")


def test_markdown_table():
    clock, log = FakeClock(), []
    rows = bench.measure([make_case("a", clock, [0.0025], log)], bench.Settings(repeats=1, min_time=0, warmup=0), clock=clock)
    md = bench.markdown(rows, metrics=["ms_median"])
    lines = md.strip().splitlines()
    assert lines[0].startswith("| kernel | impl | backend |")
    assert len(lines) == 3 and "| ms_median | 2.5 | ms |" in lines[2]


def test_explicit_format_wins_over_suffix(tmp_path):
    clock, log = FakeClock(), []
    rows = bench.measure([make_case("a", clock, [0.001], log)], bench.Settings(repeats=1, min_time=0, warmup=0), clock=clock)
    path = bench.write_rows(rows, tmp_path / "rows.dat", "csv")
    assert path.read_text().startswith("kernel,impl,backend")
    with pytest.raises(ValueError, match="results format must be one of json, csv, parquet, got 'xml'"):
        bench.write_rows(rows, tmp_path / "rows.xml", "xml")


def test_every_anchor_gets_a_speedup_row_and_scores_become_rows():
    clock, log = FakeClock(), []
    a1 = make_case("a1", clock, [0.004], log, anchor=True)
    a2 = make_case("a2", clock, [0.002], log, anchor=True)
    b = make_case("b", clock, [0.001], log, result=0.25)
    b.score = lambda r: {"bad2_total": (100 * r, "%")}
    rows = bench.measure([a1, a2, b], bench.Settings(repeats=2, min_time=0, warmup=0, sample_time=0), clock=clock)
    by = {(r["backend"], r["metric"]): r for r in rows}
    assert by[("b", "speedup_vs_a1")]["value"] == pytest.approx(4.0)
    assert by[("b", "speedup_vs_a2")]["value"] == pytest.approx(2.0)
    assert ("a1", "speedup_vs_a2") not in by and ("a2", "speedup_vs_a1") not in by
    assert by[("b", "bad2_total")]["value"] == pytest.approx(25.0) and by[("b", "bad2_total")]["unit"] == "%"


def test_groups_share_the_rounds_but_not_their_anchors():
    import dataclasses

    clock, log = FakeClock(), []
    g1 = [dataclasses.replace(make_case("a", clock, [0.004], log, anchor=True), group="one"),
          dataclasses.replace(make_case("b", clock, [0.001], log), group="one")]
    # the same names again in another group: allowed, and compared only with their own anchor
    g2 = [dataclasses.replace(make_case("a", clock, [0.004], log, anchor=True), group="two", workload="v"),
          dataclasses.replace(make_case("c", clock, [0.002], log), group="two")]
    rows = bench.measure(g1 + g2, bench.Settings(repeats=2, min_time=0, warmup=0, sample_time=0), clock=clock)
    assert log[-8:] == ["a", "b", "a", "c"] * 2  # one interleaved run
    by = {(r["backend"], r["workload"], r["metric"]): r["value"] for r in rows}
    assert by[("b", "w", "speedup_vs_a")] == pytest.approx(4.0)
    assert by[("c", "w", "speedup_vs_a")] == pytest.approx(2.0)
    assert sum(1 for r in rows if r["metric"] == "speedup_vs_a") == 2  # not b against group two's a
    with pytest.raises(ValueError, match=r"unique \(within a group\), got \['one/a', 'one/a'\]"):
        bench.measure([g1[0], g1[0]])
