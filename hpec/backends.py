"""Backend runtimes: the only module that imports and initialises Taichi and Warp.

A *target* is a pair (backend, device): backend one of ``numpy``, ``taichi``, ``warp``;
device ``cpu``, ``cuda`` or ``cuda:N``. :func:`get_runtime` gives a ready runtime for a
target, initialising the framework on first use, and raises :class:`BackendUnavailable`
naming what is missing when the target cannot run here. Nothing ever falls back to another
device or backend.

Facts that shape comparisons, recorded in every runtime's ``notes``:

- Taichi is initialised once per process (``enable_fallback=False``) and keeps that arch;
  asking later for another arch raises :class:`BackendConflict`. Run CPU and CUDA Taichi
  work in separate processes. Taichi on CPU uses all hardware threads; its ``fast_math`` is
  on (its default; ``HPEC_TAICHI_FAST_MATH=0`` turns it off, e.g. to test whether it explains
  a difference on CUDA, where it means approximate division and square root). Taichi 1.7.4 emits code for at most sm_86; newer GPUs JIT that code.
- Warp CPU kernels run on one thread. Warp's kernel cache goes to ``$HPEC_WARP_CACHE_DIR``
  when that is set, else to Warp's own default (``$WARP_CACHE_PATH`` or the user cache).
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import re
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hpec.system import cpu_model

BACKENDS = ("numpy", "taichi", "warp")
DEVICE_KINDS = ("cpu", "cuda")
WARP_CACHE_ENV = "HPEC_WARP_CACHE_DIR"

_DEVICE_RE = re.compile(r"^(cpu|cuda)(?::(\d+))?$")


class BackendError(RuntimeError):
    """Base class for errors about backends and devices."""


class BackendUnavailable(BackendError):
    """The requested (backend, device) cannot run here; the message says what is missing."""


class BackendConflict(BackendError):
    """The request conflicts with how the framework was already initialised in this process."""


def parse_device(device: str) -> tuple[str, int | None]:
    """Split ``"cpu"``, ``"cuda"`` or ``"cuda:N"`` into (kind, index).

    ``"cuda"`` means ``cuda:0``. The CPU has no index.
    """
    if not isinstance(device, str):
        raise TypeError(f"device must be a string such as 'cpu', 'cuda' or 'cuda:0', got {type(device).__name__}")
    m = _DEVICE_RE.match(device.strip().lower())
    if m is None:
        raise ValueError(f"device must be 'cpu', 'cuda' or 'cuda:N', got {device!r}")
    kind, index = m.group(1), m.group(2)
    if kind == "cpu":
        if index is not None:
            raise ValueError(f"the CPU device takes no index, got {device!r}")
        return "cpu", None
    return "cuda", int(index) if index is not None else 0


def normalize_device(device: str) -> str:
    """Return the canonical spelling of a device: ``"cpu"`` or ``"cuda:N"``."""
    kind, index = parse_device(device)
    return "cpu" if kind == "cpu" else f"cuda:{index}"


def on_device_default(flag: bool | None, backend: str, device: str) -> bool:
    """``flag`` where given; None: True for Taichi / Warp on CUDA, False otherwise (the rule of
    the SLAM pipeline's device rectification and the localiser's device search)."""
    if flag is not None:
        return bool(flag)
    return backend != "numpy" and device.startswith("cuda")


def check_backend(backend: str) -> str:
    if not isinstance(backend, str):
        raise TypeError(f"backend must be a string, one of {', '.join(BACKENDS)}; got {type(backend).__name__}")
    name = backend.strip().lower()
    if name not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    return name


# ----------------------------------------------------------------------------- CUDA probes


@dataclass(frozen=True)
class CudaDriver:
    """What the CUDA driver API says, without initialising any framework."""

    available: bool
    reason: str
    driver_api_version: str | None = None
    devices: tuple[str, ...] = ()


def _libcuda():
    """The CUDA driver library through ctypes, or None where none loads."""
    for name in ("libcuda.so.1", "libcuda.so", "nvcuda.dll"):
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    return None


def cuda_driver() -> CudaDriver:
    """Probe ``libcuda`` through ctypes: loadable, initialisable, how many devices."""
    lib = _libcuda()
    if lib is None:
        return CudaDriver(False, "no CUDA driver: libcuda.so.1 not found (no NVIDIA driver installed)")
    rc = lib.cuInit(0)
    if rc != 0:
        return CudaDriver(False, f"CUDA driver present but cuInit failed with error {rc} (no usable GPU)")
    ver = ctypes.c_int()
    lib.cuDriverGetVersion(ctypes.byref(ver))
    version = f"{ver.value // 1000}.{(ver.value % 1000) // 10}"
    count = ctypes.c_int()
    lib.cuDeviceGetCount(ctypes.byref(count))
    names = []
    for i in range(count.value):
        dev = ctypes.c_int()
        lib.cuDeviceGet(ctypes.byref(dev), i)
        buf = ctypes.create_string_buffer(256)
        lib.cuDeviceGetName(buf, 256, dev)
        names.append(buf.value.decode(errors="replace"))
    if not names:
        return CudaDriver(False, f"CUDA driver {version} found but it reports no devices", version)
    return CudaDriver(True, "ok", version, tuple(names))


def nvml_info() -> dict[str, Any]:
    """GPU names, memory and the driver version from NVML; ``{"available": False, "reason": ...}`` without it."""
    try:
        import pynvml
    except ImportError as e:
        return {"available": False, "reason": f"nvidia-ml-py not installed ({e})"}
    try:
        pynvml.nvmlInit()
    except pynvml.NVMLError as e:
        return {"available": False, "reason": f"NVML unavailable: {e}"}
    try:
        driver = pynvml.nvmlSystemGetDriverVersion()
        gpus = []
        for i in range(pynvml.nvmlDeviceGetCount()):
            h = pynvml.nvmlDeviceGetHandleByIndex(i)
            mem = pynvml.nvmlDeviceGetMemoryInfo(h)
            gpus.append({"index": i, "name": pynvml.nvmlDeviceGetName(h), "memory_bytes": int(mem.total)})
        return {"available": True, "driver_version": driver, "gpus": gpus}
    finally:
        pynvml.nvmlShutdown()


# ----------------------------------------------------------------------------- imports


# Taichi 1.7 on the CPU hands an outermost loop's iterations to its threads in blocks of at
# least 512 consecutive ones (fixed in its code generator; ``ti.loop_config(block_dim=...)`` and
# ``cpu_block_dim_adaptive`` do not change it), so a loop of 512 or fewer iterations runs on one
# thread (measured on the 2-core VM: a loop over Motorcycle's 500 rows used one core). A kernel
# whose work comes in fewer, larger units (rows, path lines, passes) loops over
# ``units * TAICHI_CPU_TASK`` iterations and does unit ``i // TAICHI_CPU_TASK`` where
# ``i % TAICHI_CPU_TASK == 0``: every unit is then a block of its own.
TAICHI_CPU_TASK = 512


def import_taichi():
    """Import taichi without its start-up banner on stdout (the library never prints)."""
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    import taichi as ti

    return ti


def import_warp():
    """Import warp quietly, with the kernel cache directory from ``$HPEC_WARP_CACHE_DIR`` if set."""
    import warp as wp

    # The library never prints: Warp's start-up banner and its "no CUDA driver" warning are
    # replaced by what availability() and BackendUnavailable say.
    wp.config.log_level = wp.LOG_ERROR
    # Honour block_dim on the CPU too, so tile kernels (a lane per element) compute the same
    # thing there as on a GPU and can be tested without one.
    wp.config.enable_cpu_blocks = True
    cache = os.environ.get(WARP_CACHE_ENV)
    if cache and not getattr(wp, "_hpec_cache_set", False):
        os.makedirs(cache, exist_ok=True)
        wp.config.kernel_cache_dir = cache
        wp._hpec_cache_set = True
    return wp


_WARP_NO_DRIVER = "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver"


@contextlib.contextmanager
def _native_stderr_filtered(known: str):
    """Drop one known line that native code writes to fd 2; pass everything else through.

    Warp's C++ runtime warns on stderr when there is no CUDA driver, even at LOG_ERROR; that
    fact reaches the user through availability() and BackendUnavailable instead.
    """
    import sys
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode(errors="replace")
            rest = "".join(line for line in text.splitlines(keepends=True) if not line.startswith(known))
            if rest:
                sys.stderr.write(rest)


def _package_missing(name: str, err: Exception) -> BackendUnavailable:
    return BackendUnavailable(f"{name} is not installed or failed to import ({err}); install the project's dependencies")


# ----------------------------------------------------------------------------- runtimes


@dataclass(frozen=True)
class Runtime:
    """A ready backend on one device.

    Attributes:
        backend: ``numpy``, ``taichi`` or ``warp``.
        device: canonical device, ``cpu`` or ``cuda:N``.
        device_name: the CPU model or the GPU's name.
        threads: CPU threads the backend's kernels use; None on a GPU.
        init_s: seconds the framework took to initialise in this process (0 for numpy).
        module: the framework's module (numpy, taichi or warp).
        notes: facts that shape comparisons (fast math, thread counts, code generation).
    """

    backend: str
    device: str
    device_name: str
    threads: int | None
    init_s: float
    module: Any = field(repr=False)
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def is_cuda(self) -> bool:
        return self.device.startswith("cuda")

    def synchronize(self) -> None:
        """Wait until every launch on this device has finished."""
        if self.backend == "taichi":
            self.module.sync()
        elif self.backend == "warp":
            self.module.synchronize_device(self.device)


_lock = threading.Lock()
_runtimes: dict[tuple[str, str], Runtime] = {}
_taichi_device: str | None = None
_warp_init_s: float | None = None  # wp.init() runs once per process, for all devices


def to_host(a) -> np.ndarray:
    """A numpy copy of a backend's array (a Warp array, a Taichi ndarray); numpy arrays as they are."""
    if isinstance(a, np.ndarray):
        return a
    if hasattr(a, "numpy"):
        return a.numpy()
    from hpec.kernels import _taichi_host  # Taichi's own to_numpy copies at ~0.5 GB/s on the CPU

    return _taichi_host.to_numpy(a)


def get_runtime(backend: str, device: str = "cpu") -> Runtime:
    """Give a ready runtime for (backend, device), initialising the framework once per process.

    Raises:
        ValueError, TypeError: the backend or device is not a valid name.
        BackendUnavailable: the combination cannot run here; the message names what is missing.
        BackendConflict: Taichi was already initialised for another arch in this process.
    """
    backend = check_backend(backend)
    device = normalize_device(device)
    with _lock:
        key = (backend, device)
        if key in _runtimes:
            return _runtimes[key]
        rt = {"numpy": _numpy_runtime, "taichi": _taichi_runtime, "warp": _warp_runtime}[backend](device)
        _runtimes[key] = rt
        return rt


def _numpy_runtime(device: str) -> Runtime:
    if device != "cpu":
        raise BackendUnavailable(f"numpy runs on the CPU only; it has no {device} device")
    import numpy as np

    return Runtime("numpy", "cpu", cpu_model(), 1, 0.0, np, {"threads": "numpy ufuncs run on one thread"})


def _taichi_runtime(device: str) -> Runtime:
    global _taichi_device
    kind, _ = parse_device(device)
    why = _taichi_missing(device)
    if why:
        raise BackendUnavailable(f"taichi on {device}: {why}")
    if _taichi_device is not None and _taichi_device != device:
        raise BackendConflict(
            f"taichi is already initialised on {_taichi_device} in this process and cannot switch to {device}; "
            "run work for each arch in its own process"
        )
    if os.environ.get("TI_ARCH"):
        raise BackendConflict(f"TI_ARCH={os.environ['TI_ARCH']} is set and would override the requested arch; unset it")
    ti = import_taichi()
    arch = ti.cuda if kind == "cuda" else ti.cpu
    t0 = time.perf_counter()
    fm = os.environ.get("HPEC_TAICHI_FAST_MATH", "1")
    if fm not in ("0", "1"):
        raise ValueError(f"HPEC_TAICHI_FAST_MATH must be 0 or 1, got {fm!r}")
    with contextlib.redirect_stdout(io.StringIO()):
        ti.init(arch=arch, enable_fallback=False, log_level=ti.WARN, fast_math=fm == "1")
    init_s = time.perf_counter() - t0
    _taichi_device = device
    cfg = ti.lang.impl.current_cfg()
    if kind == "cuda":
        name, threads = cuda_driver().devices[0], None
    else:
        name, threads = cpu_model(), int(cfg.cpu_max_num_threads)
    notes = {
        "fast_math": bool(cfg.fast_math),
        "threads": f"taichi CPU uses {threads} threads (all hardware threads)" if threads else "GPU",
        "codegen": "taichi 1.7.4 emits PTX for at most sm_86; newer GPUs JIT it" if kind == "cuda" else "LLVM x64",
    }
    return Runtime("taichi", device, name, threads, init_s, ti, notes)


def _taichi_missing(device: str) -> str | None:
    """What stops Taichi from running on ``device`` here (None when nothing), without ti.init."""
    kind, index = parse_device(device)
    try:
        ti = import_taichi()
    except Exception as e:  # noqa: BLE001 - any import failure means the package is unusable
        return str(_package_missing("taichi", e))
    if kind == "cpu":
        return None
    drv = cuda_driver()
    if not drv.available:
        return drv.reason
    if not ti._lib.core.with_cuda():
        return "this taichi build has no CUDA support"
    if index != 0:
        return f"taichi uses the first visible CUDA device only; for {device} set CUDA_VISIBLE_DEVICES={index} and ask for cuda:0"
    return None


def _warp_runtime(device: str) -> Runtime:
    kind, index = parse_device(device)
    try:
        wp = import_warp()
    except Exception as e:  # noqa: BLE001
        raise _package_missing("warp-lang", e) from e
    global _warp_init_s
    if _warp_init_s is None:
        t0 = time.perf_counter()
        with _native_stderr_filtered(_WARP_NO_DRIVER):
            wp.init()
        _warp_init_s = time.perf_counter() - t0
    init_s = _warp_init_s
    if kind == "cpu":
        if not wp.is_cpu_available():
            raise BackendUnavailable("warp on cpu: warp's CPU (LLVM) backend is not available in this install")
        name, threads = cpu_model(), 1
    else:
        if not wp.is_cuda_available():
            drv = cuda_driver()
            why = drv.reason if not drv.available else "warp found no usable CUDA device"
            raise BackendUnavailable(f"warp on {device}: {why}")
        count = wp.get_cuda_device_count()
        if index >= count:
            raise BackendUnavailable(f"warp on {device}: only {count} CUDA device(s) present")
        name, threads = wp.get_device(device).name, None
    notes = {
        "threads": "warp CPU kernels run on one thread" if kind == "cpu" else "GPU",
        "mode": wp.config.mode,
    }
    return Runtime("warp", device, name, threads, init_s, wp, notes)


class TwoStreams:
    """Work split over two device queues that may run at once: a *main* one (the device's
    current stream while :meth:`main` is entered) and a *side* one for work queued ahead (the SLAM
    pipeline's next stereo pair). Real concurrency only for Warp on CUDA (``concurrent``): the
    main queue a high-priority Warp stream, the side one a CUDA stream created non-blocking
    through the driver, so that Warp's reads and frees, which go through the legacy default
    stream, neither wait for the side's work nor order it. Elsewhere (Warp or Taichi on a CPU,
    where launches finish before they return; Taichi on CUDA, which has one queue) both are the
    device's one queue and everything runs in the order it was issued: the same results, no
    overlap. Side work must use only buffers that outlive it (no temporaries freed while it runs).
    """

    def __init__(self, rt: Runtime):
        self.rt = rt
        self.concurrent = rt.backend == "warp" and rt.is_cuda
        if not self.concurrent:
            return
        wp = rt.module
        dev = wp.get_device(rt.device)
        self._main = wp.Stream(dev, priority=-1)
        self._side = wp.Stream(dev, cuda_stream=_nonblocking_stream(dev))

    def main(self):
        """Context: the main queue current (entering waits on-device for work queued before)."""
        if not self.concurrent:
            return contextlib.nullcontext()
        return self.rt.module.ScopedStream(self._main, sync_enter=True, sync_exit=True)

    @contextlib.contextmanager
    def side(self):
        """Context: work queued here starts after everything queued on the main queue so far."""
        if not self.concurrent:
            yield
            return
        wp = self.rt.module
        self._side.wait_stream(self._main)
        with wp.ScopedStream(self._side, sync_enter=False):
            yield

    def mark(self):
        """An event at the side queue's end (None where there is one queue)."""
        return self._side.record_event() if self.concurrent else None

    def join(self, event) -> None:
        """Main-queue work queued from now on waits (on the device) for ``event``."""
        if self.concurrent and event is not None:
            self._main.wait_event(event)


_side_streams: dict = {}


def _nonblocking_stream(dev) -> int:
    """A CUDA stream handle (one per device and process, kept) that does not synchronise with
    the legacy default stream, low priority, in Warp's context for ``dev``."""
    key = str(dev)
    if key not in _side_streams:
        lib = _libcuda()
        if lib is None:
            raise BackendError(f"no CUDA driver library to create a stream on {dev}")
        ctx = ctypes.c_void_p(dev.context)
        prev = ctypes.c_void_p()
        s = ctypes.c_void_p()
        if lib.cuCtxPushCurrent_v2(ctx) != 0:
            raise BackendError(f"could not make {dev}'s context current to create a stream")
        try:
            rc = lib.cuStreamCreateWithPriority(ctypes.byref(s), ctypes.c_uint(1), ctypes.c_int(0))  # CU_STREAM_NON_BLOCKING
        finally:
            lib.cuCtxPopCurrent_v2(ctypes.byref(prev))
        if rc != 0 or not s.value:
            raise BackendError(f"cuStreamCreateWithPriority failed on {dev} with error {rc}")
        _side_streams[key] = s.value
    return _side_streams[key]


# ----------------------------------------------------------------------------- availability


def availability(backend: str, device: str) -> tuple[bool, str]:
    """Whether (backend, device) can run here, and why not, without initialising Taichi.

    Warp is initialised (it allows that without locking a device); Taichi is only imported,
    so asking about every combination does not commit the process to one Taichi arch.
    """
    backend = check_backend(backend)
    device = normalize_device(device)
    kind, index = parse_device(device)
    if (backend, device) in _runtimes:
        return True, "initialised in this process"
    if backend == "numpy":
        return (True, "ok") if kind == "cpu" else (False, f"numpy runs on the CPU only; it has no {device} device")
    if backend == "taichi":
        why = _taichi_missing(device)
        if why:
            return False, why
        if _taichi_device is not None and _taichi_device != device:
            return False, f"taichi already initialised on {_taichi_device} in this process"
        return True, "ok"
    try:
        get_runtime("warp", device)
    except BackendUnavailable as e:
        return False, str(e)
    return True, "ok"
