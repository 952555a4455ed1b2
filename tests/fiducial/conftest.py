import numpy as np
import pytest

from fiducial_nav.camera import Camera
from fiducial_nav.target import Target


@pytest.fixture
def goggles_cam():
    """640x480 with a 3.6 mm lens on 6 um pixels (f = 600 px) and mild barrel distortion."""
    return Camera(600.0, 600.0, 319.5, 239.5, 640, 480, (-0.2, 0.05, 0.001, -0.001, 0.0))


@pytest.fixture
def ccc():
    return Target.default()


def view(distance, off_axis_deg, rng=None, lateral=0.0):
    from fiducial_nav.render import look_at

    a = np.radians(off_axis_deg)
    return look_at([distance * np.sin(a) + lateral, 0.3 * lateral, -distance * np.cos(a)])
