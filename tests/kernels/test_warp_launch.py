"""Recorded Warp launches (hpec.kernels._warp_launch): a relaunch must see every argument and
dimension that changed since the call before, and none that did not."""

import numpy as np
import pytest

pytest.importorskip("warp")

from hpec.backends import import_warp  # noqa: E402
from hpec.kernels._warp_launch import Relauncher  # noqa: E402

wp = import_warp()


@wp.kernel
def _axpb(x: wp.array(dtype=wp.float32), a: float, b: int, out: wp.array(dtype=wp.float32)):
    i = wp.tid()
    out[i] = a * x[i] + float(b)


def test_relaunch_sets_changed_arguments_and_dimensions():
    r = Relauncher()
    x = wp.array(np.arange(8, dtype=np.float32), device="cpu")
    o1, o2 = wp.zeros(8, dtype=wp.float32, device="cpu"), wp.zeros(8, dtype=wp.float32, device="cpu")
    r.launch(_axpb, 8, [x, 2.0, 1, o1], "cpu")
    np.testing.assert_array_equal(o1.numpy(), 2 * np.arange(8) + 1)
    r.launch(_axpb, 8, [x, 3.0, 1, o2], "cpu")  # a new output array and a new scale
    np.testing.assert_array_equal(o2.numpy(), 3 * np.arange(8) + 1)
    np.testing.assert_array_equal(o1.numpy(), 2 * np.arange(8) + 1)  # the first output untouched
    r.launch(_axpb, 4, [x, 3.0, 5, o1], "cpu")  # back to the first array, half the threads
    np.testing.assert_array_equal(o1.numpy(), np.r_[3 * np.arange(4) + 5, 2 * np.arange(4, 8) + 1])
    y = wp.array(np.full(8, 10, np.float32), device="cpu")
    r.launch(_axpb, 8, [y, 3.0, 5, o1], "cpu")  # only the input changed
    np.testing.assert_array_equal(o1.numpy(), np.full(8, 35))
    # one slot a pattern: two slots keep their own arguments
    r.launch(_axpb, 8, [x, 1.0, 0, o2], "cpu", slot="a")
    r.launch(_axpb, 8, [y, 1.0, 0, o1], "cpu", slot="b")
    np.testing.assert_array_equal(o2.numpy(), np.arange(8))
    np.testing.assert_array_equal(o1.numpy(), np.full(8, 10))
    with pytest.raises(ValueError, match="3 arguments, 4 when recorded"):
        r.launch(_axpb, 8, [x, 1.0, 0], "cpu")
    cmd = r.command(_axpb, 8, [x, 0.5, 0, o2], "cpu")  # set, not launched
    np.testing.assert_array_equal(o2.numpy(), np.arange(8))
    cmd.launch()
    np.testing.assert_array_equal(o2.numpy(), 0.5 * np.arange(8))
