"""The processor catalogue: one YAML file per processor under ``catalogue/``.

Every number is a mapping ``{value, unit, basis, source}``: ``basis`` is ``datasheet`` (the
figure as the cited document states it), ``derived`` (computed from datasheet facts, the
formula in ``source``), ``assumed`` (an estimate, said why) or ``unknown`` (``value`` null).
Tables carry the basis beside each figure, so an assumed number is never read as a measured one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

CATALOGUE_DIR = Path(__file__).with_name("catalogue")
BASES = ("datasheet", "derived", "assumed", "unknown")
CLASSES = ("CPU", "DSP", "FPGA", "GPU", "SoC")
UNITS = {"peak_fp32": ("GFLOP/s",), "peak_int32": ("GOP/s",), "tdp": ("W",), "power_typical": ("W",),
         "memory_bandwidth": ("GB/s",)}


@dataclass(frozen=True)
class Figure:
    value: float | None
    unit: str | None
    basis: str
    source: str

    @property
    def known(self) -> bool:
        return self.value is not None


@dataclass(frozen=True)
class Processor:
    key: str
    name: str
    cls: str
    year: int
    group: str  # "thesis 2009", "space", "embedded today", "server today"
    figures: dict[str, Figure]
    caches: dict[str, Figure] = field(default_factory=dict)
    radiation: dict = field(default_factory=dict)
    notes: str = ""

    def value(self, name: str) -> float | None:
        return self.figures[name].value

    def basis(self, name: str) -> str:
        return self.figures[name].basis


def _figure(d, where: str) -> Figure:
    if not isinstance(d, dict) or set(d) != {"value", "unit", "basis", "source"}:
        raise ValueError(f"{where}: a number needs exactly value, unit, basis and source, got {d!r}")
    if d["basis"] not in BASES:
        raise ValueError(f"{where}: basis must be one of {', '.join(BASES)}, got {d['basis']!r}")
    if not isinstance(d["source"], str) or not d["source"].strip():
        raise ValueError(f"{where}: a source is required")
    v = d["value"]
    if d["basis"] == "unknown":
        if v is not None:
            raise ValueError(f"{where}: an unknown figure has value null")
        return Figure(None, None, "unknown", d["source"])
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{where}: value must be a positive finite number, got {v!r}")
    if not isinstance(d["unit"], str):
        raise ValueError(f"{where}: unit missing")
    return Figure(float(v), d["unit"], d["basis"], d["source"])


def load_processor(path) -> Processor:
    import yaml

    p = Path(path)
    d = yaml.safe_load(p.read_text())
    need = ("key", "name", "class", "year", "group", *UNITS)
    missing = [k for k in need if k not in d]
    if missing:
        raise ValueError(f"{p.name}: missing {', '.join(missing)}")
    if d["class"] not in CLASSES:
        raise ValueError(f"{p.name}: class must be one of {', '.join(CLASSES)}, got {d['class']!r}")
    figs = {}
    for k, units in UNITS.items():
        f = _figure(d[k], f"{p.name}: {k}")
        if f.known and f.unit not in units:
            raise ValueError(f"{p.name}: {k} must be in {' or '.join(units)}, got {f.unit!r}")
        figs[k] = f
    caches = {k: _figure(v, f"{p.name}: caches.{k}") for k, v in (d.get("caches") or {}).items()}
    return Processor(d["key"], d["name"], d["class"], int(d["year"]), d["group"], figs, caches,
                     d.get("radiation") or {}, d.get("notes") or "")


def load_catalogue(keys=None, directory=CATALOGUE_DIR) -> list[Processor]:
    """Every processor (or those in ``keys``), sorted by group then year."""
    procs = [load_processor(p) for p in sorted(Path(directory).glob("*.yaml"))]
    if keys is not None:
        keys = list(keys)
        known = {p.key for p in procs}
        bad = [k for k in keys if k not in known]
        if bad:
            raise ValueError(f"unknown processor(s) {', '.join(bad)}; the catalogue has {', '.join(sorted(known))}")
        procs = [p for p in procs if p.key in keys]
    order = {"thesis 2009": 0, "space": 1, "embedded today": 2, "server today": 3}
    return sorted(procs, key=lambda p: (order.get(p.group, 9), p.year, p.key))
