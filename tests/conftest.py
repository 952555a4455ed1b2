"""The backend x device matrix.

Options ``--backend`` and ``--device`` (comma lists; environment fallbacks ``HPEC_TEST_BACKENDS``
and ``HPEC_TEST_DEVICES``) choose the targets; a test that takes the ``target`` fixture runs
once per target (``accel_target``: Taichi and Warp only; ``taichi_target``/``warp_target``: one
framework's), and a target that cannot run here is skipped with its reason. Taichi keeps
one arch per process, so a CUDA Taichi target after a CPU one in the same session is skipped
with that reason too: run ``--device cuda`` in its own pytest process.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

DEFAULT_BACKENDS = "numpy,taichi,warp"
DEFAULT_DEVICES = "cpu,cuda"


def pytest_addoption(parser):
    parser.addoption(
        "--backend",
        default=os.environ.get("HPEC_TEST_BACKENDS", DEFAULT_BACKENDS),
        help=f"comma-separated backends to test (env HPEC_TEST_BACKENDS; default {DEFAULT_BACKENDS})",
    )
    parser.addoption(
        "--device",
        default=os.environ.get("HPEC_TEST_DEVICES", DEFAULT_DEVICES),
        help=f"comma-separated devices to test (env HPEC_TEST_DEVICES; default {DEFAULT_DEVICES})",
    )


def pytest_configure(config):
    # Each xdist worker gets its own Warp kernel cache, kept between runs so later runs load
    # compiled kernels instead of compiling again.
    if "HPEC_WARP_CACHE_DIR" not in os.environ:
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
        os.environ["HPEC_WARP_CACHE_DIR"] = str(base / "hpec" / "warp-tests" / worker)


def _split(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


# Fixtures of the matrix: every chosen backend, only the accelerated ones (compared with the
# numpy reference), or one framework's (tests of a kernel variant only it has).
_MATRIX = {"target": None, "accel_target": ("taichi", "warp"), "taichi_target": ("taichi",), "warp_target": ("warp",)}


def pytest_generate_tests(metafunc):
    from hpec import backends

    for name, only in _MATRIX.items():
        if name not in metafunc.fixturenames:
            continue
        bs = [backends.check_backend(b) for b in _split(metafunc.config.getoption("backend"))]
        bs = [b for b in bs if only is None or b in only]
        ds = [backends.normalize_device(d) for d in _split(metafunc.config.getoption("device"))]
        pairs = [(b, d) for d in ds for b in bs]
        metafunc.parametrize(name, pairs, ids=[f"{b}-{d}" for b, d in pairs], indirect=True)


def _runtime(request):
    from hpec import backends

    backend, device = request.param
    try:
        return backends.get_runtime(backend, device)
    except (backends.BackendUnavailable, backends.BackendConflict) as e:
        pytest.skip(str(e))


@pytest.fixture
def target(request):
    """A ready :class:`hpec.backends.Runtime` for this test's (backend, device), or a skip saying why not."""
    return _runtime(request)


@pytest.fixture
def accel_target(request):
    """As ``target``, over Taichi and Warp only: for tests that compare with the numpy reference."""
    return _runtime(request)


@pytest.fixture
def taichi_target(request):
    return _runtime(request)


@pytest.fixture
def warp_target(request):
    return _runtime(request)


@pytest.fixture(scope="session")
def shared_data():
    """``shared_data("rgbd_3dmatch")``: that folder of the shared data (``$HPEC_DATA`` or
    ``../shared/data``), or a skip that names it, as the data-reading tests do."""
    from hpec.stereo.data import data_dir

    def need(name: str) -> Path:
        folder = data_dir() / name
        if not folder.is_dir():
            pytest.skip(f"no {name} data in {folder}")
        return folder

    return need


@pytest.fixture
def rng(request):
    """A generator seeded from the test's name, so every test draws its own fresh inputs."""
    import zlib

    import numpy as np

    return np.random.default_rng(zlib.crc32(request.node.nodeid.encode()))
