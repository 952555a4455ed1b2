"""Memory footprint of a kernel plan: the bytes of every device buffer (Taichi ndarray, Warp
array) and host numpy array the plan holds, found by walking its attributes (nested lists,
tuples, dicts and plans included, each buffer counted once). Pinned Warp arrays (a GPU plan's
staging buffers for read-backs and uploads) count as host bytes."""

from __future__ import annotations

import numpy as np


def _nbytes(obj) -> int | None:
    if isinstance(obj, np.ndarray):
        return int(obj.nbytes)
    mod = type(obj).__module__ or ""
    if mod.startswith("warp") and hasattr(obj, "capacity"):
        return int(obj.capacity)
    if mod.startswith("taichi") and hasattr(obj, "shape") and hasattr(obj, "dtype"):
        import taichi as ti

        elem = {ti.u8: 1, ti.i8: 1, ti.u16: 2, ti.i16: 2, ti.i32: 4, ti.u32: 4, ti.f32: 4, ti.i64: 8, ti.u64: 8,
                ti.f64: 8}.get(obj.dtype)
        if elem is None:
            return None
        return int(np.prod(obj.shape)) * elem
    return None


def _on_host(obj) -> bool:
    """A framework buffer in pinned host memory (a Warp array with ``pinned``: a GPU plan's
    staging buffer for its read-backs and uploads), counted as host bytes."""
    return (type(obj).__module__ or "").startswith("warp") and bool(getattr(obj, "pinned", False))


def plan_bytes(plan) -> dict[str, int]:
    """{"device": bytes in framework buffers, "host": bytes in numpy arrays} held by ``plan``."""
    seen, out = set(), {"device": 0, "host": 0}

    def walk(o, depth=0):
        if id(o) in seen or depth > 4:
            return
        seen.add(id(o))
        n = _nbytes(o)
        if n is not None:
            out["host" if isinstance(o, np.ndarray) or _on_host(o) else "device"] += n
            return
        if isinstance(o, dict):
            for v in o.values():
                walk(v, depth + 1)
        elif isinstance(o, (list, tuple)):
            for v in o:
                walk(v, depth + 1)
        elif hasattr(o, "__dict__") and type(o).__module__.startswith(("hpec", "fiducial_nav")):
            for v in vars(o).values():
                walk(v, depth + 1)

    walk(plan)
    return out
