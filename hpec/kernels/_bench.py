"""Turn a kernel's plan (prepare in the constructor, ``run``, ``fetch``) into a benchmark case."""

from __future__ import annotations

import importlib
from typing import Any, Callable, Sequence

from hpec import backends, system
from hpec.bench import Case, Work


def backend_module(package: str, backend: str):
    """The kernel's implementation module for ``backend`` (``_numpy``, ``_taichi``, ``_warp``), imported on demand."""
    return importlib.import_module(f"{package}._{backends.check_backend(backend)}")


def versions_for(backend: str) -> dict[str, Any]:
    names = {"numpy": (), "taichi": ("taichi",), "warp": ("warp-lang",)}[backend]
    return system.package_versions(("numpy",) + names)


def plan_case(
    *,
    kernel: str,
    rt: backends.Runtime,
    workload: str,
    make_plan: Callable[[], Any],
    work: Sequence[Work],
    params: dict[str, Any],
    check: Callable[[Any], None] | None,
    anchor: bool = False,
    impl: str = "hpec",
) -> Case:
    """A case for one of the project's kernels on ``rt``; its label is the backend's name (with
    the impl's suffix where it has one: ``hpec_vec`` on Taichi is ``taichi_vec``)."""
    return Case(
        kernel=kernel,
        impl=impl,
        backend=rt.backend,
        device=rt.device,
        device_name=rt.device_name,
        workload=workload,
        prepare=make_plan,
        run=lambda plan: plan.run(),
        sync=rt.synchronize,
        fetch=lambda plan: plan.fetch(),
        check=check,
        work=work,
        params={**params, **rt.notes},
        threads=rt.threads,
        versions=versions_for(rt.backend),
        init_s=rt.init_s,
        anchor=anchor,
        label=rt.backend + impl[len("hpec"):] if impl.startswith("hpec") else f"{rt.backend}_{impl}",
    )
