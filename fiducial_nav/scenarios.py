"""Random viewing geometries and synthetic detections, shared by tests, benchmarks and studies."""

from __future__ import annotations

import numpy as np

from fiducial_nav.render import look_at


def random_view(rng, distance=(0.3, 3.0), off_axis_deg=(-60.0, 60.0), roll_deg=(-180.0, 180.0),
                camera=None, target=None, margin_px: float = 20.0, tries: int = 100):
    """(R, t) of a camera at a random distance and off-axis angle (about the target's y and x
    axes), rolled about its optical axis, aimed near the target's centre. With ``camera`` and
    ``target`` the draw is repeated until all four markers lie ``margin_px`` inside the image."""
    for _ in range(tries):
        d = rng.uniform(*distance)
        a, b = np.radians(rng.uniform(*off_axis_deg)), np.radians(rng.uniform(*off_axis_deg) / 2)
        pos = d * np.array([np.sin(a) * np.cos(b), np.sin(b), -np.cos(a) * np.cos(b)])
        aim = np.array([rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), 0.0])
        R, t = look_at(pos, aim)
        r = np.radians(rng.uniform(*roll_deg))
        Rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
        R, t = Rz @ R, Rz @ t
        if camera is None or target is None:
            return R, t
        corners = np.array([[m.x + m.outer_radius * np.cos(a), m.y + m.outer_radius * np.sin(a), 0.0]
                            for m in target.markers for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)])
        px = camera.project(corners, R, t)
        if np.all(px >= margin_px) and np.all(px[:, 0] < camera.width - margin_px) \
                and np.all(px[:, 1] < camera.height - margin_px):
            return R, t
    raise RuntimeError(f"no view with the markers inside the image in {tries} draws")
