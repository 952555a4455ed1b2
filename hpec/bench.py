"""Benchmark harness: timed cases, interleaved with their anchor, reported as tidy rows.

A :class:`Case` is defined by three callables:

- ``prepare()`` allocates and uploads, and returns the state the other two take;
- ``run(state)`` only launches the work (no allocation, no transfer);
- ``fetch(state)`` downloads the result, which ``check(result)`` verifies (raise on error).

:func:`measure` prepares every case, times its first call (compilation, or a cache load)
apart, warms up, then takes samples: k back-to-back ``run`` calls and one device
synchronisation inside the timed region, divided by k (k chosen per case so a sample lasts
``sample_time``; 1 for anything slower). Cases are interleaved (A B A B ...) so machine
drift hits all of them alike, until each has at least ``repeats`` samples and the timed runs
together last ``min_time`` seconds. Anchor cases are the peers every other case is compared
with: the harness writes a ``speedup_vs_<anchor>`` row per anchor, the median of per-round
ratios anchor_time / case_time. A case's ``score`` turns its fetched result into accuracy
rows (one sample each).

Rows have the columns in :data:`COLUMNS`; :func:`write_rows` writes JSON, CSV or Parquet and
:func:`markdown` renders the table for a terminal.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from hpec import system

COLUMNS = (
    "kernel",
    "impl",
    "backend",
    "device",
    "device_name",
    "workload",
    "params",
    "metric",
    "value",
    "unit",
    "repeats",
    "min",
    "max",
    "iqr",
    "commit",
    "host",
    "threads",
    "versions",
    "timestamp",
)


@dataclass(frozen=True)
class Work:
    """An amount of work done by one ``run``, turned into a rate: ``amount / seconds`` in ``unit``."""

    metric: str  # e.g. "bandwidth"
    amount: float  # per run, already in the unit's numerator (e.g. GB)
    unit: str  # e.g. "GB/s"


@dataclass
class Case:
    """One thing to time. ``label`` names it in ``speedup_vs_<label>`` when it is the anchor."""

    kernel: str
    impl: str
    backend: str
    device: str
    device_name: str
    workload: str
    prepare: Callable[[], Any]
    run: Callable[[Any], None]
    sync: Callable[[], None] = lambda: None
    fetch: Callable[[Any], Any] | None = None
    check: Callable[[Any], None] | None = None
    work: Sequence[Work] = ()
    params: dict[str, Any] = field(default_factory=dict)
    threads: int | None = None
    versions: dict[str, Any] = field(default_factory=dict)
    init_s: float | None = None
    anchor: bool = False
    label: str | None = None
    # Accuracy of the fetched result, e.g. {"bad2_total": (18.3, "%")}: one row each.
    score: Callable[[Any], dict[str, tuple[float, str]]] | None = None
    # Cases of several benchmarks timed in one interleaved run: names are unique within a group,
    # and a case is compared only with its own group's anchors.
    group: str = ""

    @property
    def name(self) -> str:
        return self.label or f"{self.impl}_{self.backend}"


class CheckFailed(AssertionError):
    """A case's fetched result failed its check: its timings are not reported."""


@dataclass(frozen=True)
class Settings:
    repeats: int = 10
    min_time: float = 0.5  # seconds of timed runs, all cases together, at least
    warmup: int = 2
    max_repeats: int = 100_000
    # A sample is the mean of k back-to-back runs synchronised once, k chosen so a sample
    # lasts at least this long: a GPU kernel of ~1 ms interleaved with a CPU anchor of
    # ~100 ms would otherwise start each sample on a GPU gone idle (lower clocks).
    sample_time: float = 0.02
    max_runs_per_sample: int = 1000

    def __post_init__(self):
        for name in ("repeats", "warmup", "max_repeats"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < (1 if name != "warmup" else 0):
                raise ValueError(f"{name} must be an integer >= {1 if name != 'warmup' else 0}, got {v!r}")
        for name in ("min_time", "sample_time"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number of seconds >= 0, got {v!r}")
        if not isinstance(self.max_runs_per_sample, int) or self.max_runs_per_sample < 1:
            raise ValueError(f"max_runs_per_sample must be an integer >= 1, got {self.max_runs_per_sample!r}")
        if self.max_repeats < self.repeats:
            raise ValueError(f"max_repeats ({self.max_repeats}) must be >= repeats ({self.repeats})")


def _stats(samples: np.ndarray) -> dict[str, float]:
    q1, med, q3 = np.percentile(samples, [25, 50, 75])
    return {"value": float(med), "min": float(samples.min()), "max": float(samples.max()), "iqr": float(q3 - q1)}


def measure(
    cases: Sequence[Case],
    settings: Settings = Settings(),
    *,
    progress: bool = False,
    clock: Callable[[], float] = time.perf_counter,
) -> list[dict[str, Any]]:
    """Time ``cases`` interleaved and return tidy rows (see the module docstring).

    Args:
        cases: at least one case; any number with ``anchor=True``.
        settings: repeats, minimum timed seconds (all cases together), warm-up runs.
        progress: show a progress bar on stderr (it stays hidden for runs under two seconds).
        clock: seconds as a float; replaceable so tests can drive the harness deterministically.

    Raises:
        ValueError: no cases, or duplicate case names.
        CheckFailed: a case's result failed its check.
    """
    cases = list(cases)
    if not cases:
        raise ValueError("measure() needs at least one case")
    names = [(c.group, c.name) for c in cases]
    if len(set(names)) != len(names):
        shown = [f"{g}/{n}" if g else n for g, n in names]
        raise ValueError(f"case names must be unique (within a group), got {shown}")

    from tqdm.auto import tqdm

    states, prepare_s, first_s, per_sample = [], [], [], []
    for c in cases:
        t0 = clock()
        s = c.prepare()
        t1 = clock()
        c.run(s)
        c.sync()
        t2 = clock()
        for _ in range(settings.warmup):
            c.run(s)
        c.sync()
        t3 = clock()
        c.run(s)
        c.sync()
        one = clock() - t3
        k = 1 if one <= 0 else math.ceil(settings.sample_time / one)
        states.append(s)
        prepare_s.append(t1 - t0)
        first_s.append(t2 - t1)
        per_sample.append(max(1, min(k, settings.max_runs_per_sample)))

    samples: list[list[float]] = [[] for _ in cases]
    total = [0.0 for _ in cases]
    bar = tqdm(total=settings.repeats, desc="timing", unit="round", disable=not progress, delay=2.0, leave=False)
    rounds = 0
    try:
        # Stop once every case has `repeats` samples and the timed runs together lasted
        # `min_time`: a slow anchor interleaved with a fast GPU case ends the loop early
        # instead of being run for min_time / (GPU time) rounds.
        while rounds < settings.max_repeats and (rounds < settings.repeats or sum(total) < settings.min_time):
            for i, c in enumerate(cases):
                k, st = per_sample[i], states[i]
                t0 = clock()
                for _ in range(k):
                    c.run(st)
                c.sync()
                dt = clock() - t0
                samples[i].append(dt / k)
                total[i] += dt
            rounds += 1
            if rounds > bar.total:
                bar.total = rounds
            bar.update(1)
    finally:
        bar.close()

    scores: list[dict[str, tuple[float, str]]] = []
    for c, s in zip(cases, states):
        scores.append({})
        if c.fetch is not None:
            result = c.fetch(s)
            if c.check is not None:
                try:
                    c.check(result)
                except AssertionError as e:
                    raise CheckFailed(f"{c.name} on {c.device}: result check failed: {e}") from e
            if c.score is not None:
                scores[-1] = c.score(result)

    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    common = {"commit": system.commit(), "host": system.host(), "timestamp": stamp}
    rows: list[dict[str, Any]] = []
    anchor_idx = [i for i, c in enumerate(cases) if c.anchor]
    for i, c in enumerate(cases):
        t = np.asarray(samples[i])
        base = {
            "kernel": c.kernel,
            "impl": c.impl,
            "backend": c.backend,
            "device": c.device,
            "device_name": c.device_name,
            "workload": c.workload,
            "params": json.dumps({**c.params, "runs_per_sample": per_sample[i]}, sort_keys=True),
            "threads": c.threads,
            "versions": json.dumps(c.versions, sort_keys=True),
            **common,
        }

        def row(metric, unit, stats, repeats, _base=base):
            rows.append({**_base, "metric": metric, "unit": unit, "repeats": repeats, **stats})

        single = lambda v: {"value": float(v), "min": float(v), "max": float(v), "iqr": 0.0}  # noqa: E731
        if c.init_s is not None:
            row("init_time", "s", single(c.init_s), 1)
        row("prepare_time", "s", single(prepare_s[i]), 1)
        row("first_call_time", "s", single(first_s[i]), 1)
        row("ms_median", "ms", _stats(t * 1e3), len(t))
        for w in c.work:
            row(w.metric, w.unit, _stats(w.amount / t), len(t))
        for name, (value, unit) in scores[i].items():
            row(name, unit, single(value), 1)
        if not c.anchor:
            for j in (j for j in anchor_idx if cases[j].group == c.group):
                ratio = np.asarray(samples[j]) / t
                row(f"speedup_vs_{cases[j].name}", "x", _stats(ratio), len(t))
    return rows


# ----------------------------------------------------------------------------- output


def to_frame(rows: Sequence[dict[str, Any]]):
    import pandas as pd

    return pd.DataFrame(list(rows), columns=list(COLUMNS))


FORMATS = ("json", "csv", "parquet")


def results_format(path: str | Path, fmt: str | None = None) -> str:
    """The format rows go to ``path`` in: ``fmt`` if given, else the suffix (.json, .csv, .parquet)."""
    if fmt is None:
        fmt = Path(path).suffix.lower().lstrip(".")
        if fmt not in FORMATS:
            raise ValueError(f"results file must end in .json, .csv or .parquet, got {Path(path).name!r}")
    elif fmt not in FORMATS:
        raise ValueError(f"results format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    return fmt


def write_rows(rows: Sequence[dict[str, Any]], path: str | Path, fmt: str | None = None) -> Path:
    """Write rows to ``path`` as ``fmt`` (json, csv, parquet), by default as the suffix says."""
    path = Path(path)
    suffix = "." + results_format(path, fmt)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".json":
        path.write_text(json.dumps([{k: r.get(k) for k in COLUMNS} for r in rows], indent=1) + "\n")
    elif suffix == ".csv":
        to_frame(rows).to_csv(path, index=False)
    else:
        to_frame(rows).to_parquet(path, index=False)
    return path


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """Read rows written by :func:`write_rows`."""
    import pandas as pd

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        return json.loads(path.read_text())
    frame = pd.read_csv(path) if suffix == ".csv" else pd.read_parquet(path)
    return frame.to_dict(orient="records")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if v == 0 or not math.isfinite(v):
            return f"{v:g}"
        return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.4e}"
    return str(v)


def markdown(rows: Sequence[dict[str, Any]], *, metrics: Sequence[str] | None = None) -> str:
    """A markdown table of the rows (optionally only some metrics) for the terminal."""
    frame = to_frame(rows)
    if metrics is not None:
        frame = frame[frame["metric"].isin(list(metrics)) | frame["metric"].str.startswith("speedup_vs_")]
    cols = ["kernel", "impl", "backend", "device", "workload", "metric", "value", "unit", "min", "max", "iqr", "repeats"]
    frame = frame[cols]
    header = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    body = "".join("| " + " | ".join(_fmt(v) for v in rec) + " |\n" for rec in frame.itertuples(index=False))
    return header + body
