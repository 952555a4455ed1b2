"""Taichi rounds a bare Python float literal in a kernel to its default float type (float32 here,
``ti.init`` keeps the default) even where it meets a float64 value: ``x < 1e300`` compares with
inf, ``x * 0.1`` multiplies by 0.100000001, ``sx - 1.000001`` (sx an i32) is 142.0 for sx = 143.
The last one put the Taichi localiser's trilinear reads one row past the distance field for
points beyond its far faces (a CUDA illegal address on the H100, 2026-12-15). So a literal in a
Taichi kernel or function must be exact in float32, or say its type (``ti.f64(...)``,
``ti.f32(...)``, ``ti.cast(..., ...)``)."""

import ast
import pathlib

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SOURCES = sorted(p for d in ("hpec", "studies") for p in (ROOT / d).rglob("*.py")
                 if "ti.kernel" in (text := p.read_text()) or "ti.func" in text)
TYPED = {"f64", "f32", "cast"}


def _is_taichi_fn(node) -> bool:
    for d in node.decorator_list:
        target = d.func if isinstance(d, ast.Call) else d
        if isinstance(target, ast.Attribute) and target.attr in ("kernel", "func") \
                and isinstance(target.value, ast.Name) and target.value.id == "ti":
            return True
    return False


def bare_inexact_literals(source: str) -> list[tuple[int, float]]:
    """(line, value) of the float literals in Taichi kernels / functions that float32 cannot hold
    exactly and that no ti.f64 / ti.f32 / ti.cast wraps."""
    tree = ast.parse(source)
    found = []

    def visit(node, typed):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in TYPED \
                and isinstance(node.func.value, ast.Name) and node.func.value.id == "ti":
            typed = True
        if isinstance(node, ast.Constant) and type(node.value) is float and not typed:
            v = node.value
            if np.isfinite(v) and float(np.float32(v)) != v:
                found.append((node.lineno, v))
        for child in ast.iter_child_nodes(node):
            visit(child, typed)

    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef) and _is_taichi_fn(fn):
            for stmt in fn.body:
                visit(stmt, False)
    return found


def test_the_scan_sees_taichi_sources():
    names = {p.relative_to(ROOT).as_posix() for p in SOURCES}
    assert {"hpec/kernels/register/_taichi.py", "hpec/kernels/wavefront/_taichi.py",
            "hpec/kernels/sgm/_taichi.py"} <= names


def test_the_scan_finds_the_bugs_it_is_for():
    src = (
        "import taichi as ti\n"
        "@ti.kernel\n"
        "def k(sx: ti.i32, x: ti.f64):\n"
        "    hi = sx - 1.000001\n"          # flagged
        "    ok = ti.cast(sx, ti.f64) - ti.f64(1.000001)\n"
        "    if x < 1e300:\n"               # flagged
        "        x = x * 0.5 + 1.0\n"       # exact in float32
        "@ti.func\n"
        "def f(x):\n"
        "    return x * 0.1\n"              # flagged
        "def host():\n"
        "    return 0.1\n"                  # not a kernel
    )
    assert bare_inexact_literals(src) == [(4, 1.000001), (6, 1e300), (10, 0.1)]


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_bare_inexact_float_literal_in_a_taichi_kernel(path):
    bad = bare_inexact_literals(path.read_text())
    assert not bad, f"{path.relative_to(ROOT)}: float literals Taichi rounds to float32 (line, value): {bad}"
