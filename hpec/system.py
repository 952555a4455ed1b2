"""Facts about this machine and this checkout: CPU, caches, memory, package versions, commit.

Nothing here imports taichi or warp; package versions come from installed metadata.
"""

from __future__ import annotations

import os
import platform
import socket
import subprocess
from importlib import metadata
from pathlib import Path

# Distribution names whose versions go into results and `hpec info`.
PACKAGES = (
    "numpy",
    "taichi",
    "warp-lang",
    "opencv-python-headless",
    "open3d",
    "pandas",
    "scipy",
    "pyoctomap",
    "scikit-image",
    "nvidia-ml-py",
)


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def cpu_threads() -> int:
    """Hardware threads this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def cache_sizes() -> dict[str, int]:
    """Cache sizes in bytes by level name (``L1d``, ``L2``, ``L3``) from sysfs, for CPU 0."""
    out: dict[str, int] = {}
    base = Path("/sys/devices/system/cpu/cpu0/cache")
    for idx in sorted(base.glob("index*")):
        try:
            level = (idx / "level").read_text().strip()
            kind = (idx / "type").read_text().strip()
            size = (idx / "size").read_text().strip()
        except OSError:
            continue
        if kind == "Instruction":
            continue
        name = f"L{level}d" if kind == "Data" else f"L{level}"
        mult = {"K": 1024, "M": 1024**2, "G": 1024**3}.get(size[-1], 1)
        out[name] = int(size.rstrip("KMG")) * mult
    return out


def last_level_cache_bytes() -> int | None:
    sizes = cache_sizes()
    return max(sizes.values()) if sizes else None


def memory_bytes() -> int | None:
    try:
        with open("/proc/meminfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def package_versions(names=PACKAGES) -> dict[str, str | None]:
    """Installed versions (None when a package is absent), plus Python's."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def commit() -> str:
    """Short commit of the checkout holding this package, ``+dirty`` when it has local changes.

    ``$HPEC_COMMIT`` names it where the code runs from a copy without ``.git`` (the GPU
    machine receives the working tree only).
    """
    if os.environ.get("HPEC_COMMIT"):
        return os.environ["HPEC_COMMIT"]
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True, timeout=10
        )
        if sha.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        return sha.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def host() -> str:
    return socket.gethostname()


def describe() -> dict:
    """Everything `hpec info` shows: targets with availability, host, packages, GPUs."""
    from hpec import backends

    targets = []
    for backend in backends.BACKENDS:
        for device in ("cpu", "cuda"):
            ok, why = backends.availability(backend, device)
            targets.append(
                {
                    "backend": backend,
                    "device": device,
                    "available": ok,
                    "reason": why,
                    "threads": _threads_for(backend, device) if ok else None,
                }
            )
    gpu = backends.nvml_info()
    drv = backends.cuda_driver()
    return {
        "targets": targets,
        "host": {
            "hostname": host(),
            "platform": platform.platform(),
            "cpu_model": cpu_model(),
            "cpu_threads": cpu_threads(),
            "cpu_count": os.cpu_count(),
            "caches_bytes": cache_sizes(),
            "memory_bytes": memory_bytes(),
        },
        "cuda": {
            "driver_available": drv.available,
            "reason": drv.reason,
            "driver_api_version": drv.driver_api_version,
            "devices": list(drv.devices),
        },
        "nvml": gpu,
        "versions": package_versions(),
        "commit": commit(),
    }


def _threads_for(backend: str, device: str) -> int | None:
    """CPU threads a backend's kernels use on this machine (None on a GPU)."""
    if device != "cpu":
        return None
    # Taichi sizes its CPU pool by std::thread::hardware_concurrency(), i.e. os.cpu_count().
    return {"numpy": 1, "warp": 1, "taichi": os.cpu_count() or 1}[backend]
