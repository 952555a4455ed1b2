"""The user-code loop (thesis Algorithm 1): initialise, wait for the test to start, then per frame
capture both images, call the user's function, send its control, optionally stream an image,
until the test terminates; close everything and summarise.

A user program is a Python file defining ``step(ctx, frame)`` (returning None or a control
``(mode, values)`` for :meth:`Spheres.send_ctrl`) and optionally ``init(ctx)`` and
``finish(ctx)``. ``ctx`` carries ``optics``, ``spheres``, ``server`` (or None), ``camera`` (the
camera model of the rendered source, or None) and a free ``state`` dict.
"""

from __future__ import annotations

import importlib.util
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Context:
    optics: object
    spheres: object
    server: object = None
    camera: object = None
    sim: object = None
    state: dict = field(default_factory=dict)


@dataclass
class Summary:
    frames: int
    late: int
    dropped: int
    loop_ms: dict  # percentiles of the time from a frame's return to its control being sent
    controls: int
    images_sent: int
    ended: str  # "terminated", "source exhausted", "max frames", "no test start"
    link: dict

    def lines(self) -> list[str]:
        p = self.loop_ms
        return [f"frames {self.frames} (late {self.late}, dropped {self.dropped}); controls {self.controls}; "
                f"images sent {self.images_sent}; ended: {self.ended}",
                "loop ms: " + ", ".join(f"{k} {v:.2f}" for k, v in p.items()),
                "SPHERES link: " + ", ".join(f"{k} {v}" for k, v in self.link.items())]


def load_user_code(path):
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"user code {path!r}: no such file")
    spec = importlib.util.spec_from_file_location(f"goggles_user_{p.stem}", p)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    if not callable(getattr(mod, "step", None)):
        raise ValueError(f"{path}: a user program defines step(ctx, frame)")
    return mod


def run(user, ctx: Context, *, stream_every: int = 0, max_frames: int | None = None,
        start_timeout: float = 10.0) -> Summary:
    """Algorithm 1 with ``user`` (a module or object with ``step``, optional ``init``/``finish``)."""
    loop = []
    controls = sent = 0
    ended = "no test start"
    try:
        if hasattr(user, "init"):
            user.init(ctx)
        if ctx.spheres.wait_test_start(start_timeout):
            ctx.optics.start()
            ended = "terminated"
            while not ctx.spheres.test_terminated():
                if max_frames is not None and ctx.optics.stats.frames >= max_frames:
                    ended = "max frames"
                    break
                f = ctx.optics.capture_two_images()
                if f is None:
                    ended = "source exhausted"
                    break
                t0 = time.perf_counter()
                u = user.step(ctx, f)
                if u is not None:
                    ctx.spheres.send_ctrl(*u)
                    controls += 1
                if ctx.server is not None and stream_every and f.index % stream_every == 0:
                    from fiducial_nav.goggles.network import downscale_image

                    ctx.server.send_image(downscale_image(f.left), 0, f.t_left)
                    sent += 1
                loop.append(time.perf_counter() - t0)
        if hasattr(user, "finish"):
            user.finish(ctx)
    finally:
        for part in (ctx.optics, ctx.server, ctx.spheres, ctx.sim):
            if part is not None:
                part.close()
    ms = np.array(loop) * 1e3
    pct = {f"p{q}": float(np.percentile(ms, q)) for q in (50, 90, 99)} if ms.size else {}
    if ms.size:
        pct["max"] = float(ms.max())
    st = ctx.optics.stats
    s = ctx.spheres.stats
    return Summary(st.frames, st.late, st.dropped, pct, controls, sent, ended,
                   {"messages": s.messages, "bad_checksum": s.bad_checksum, "unknown_id": s.unknown_id,
                    "bad_length": s.bad_length, "skipped_bytes": s.skipped_bytes})


def render_sim_source(sim, camera=None, target=None, baseline: float = 0.1, supersample: int = 2, seed: int = 0):
    """A stereo source rendering the CCC target (at the inertial origin, facing -z) from the
    simulated satellite's true pose: camera frame = body frame, the right camera ``baseline``
    metres along body x. Returns (render(t), camera)."""
    from fiducial_nav.camera import Camera
    from fiducial_nav.goggles.spheres import quat_to_matrix
    from fiducial_nav.render import Imaging, render_target
    from fiducial_nav.target import Target

    camera = camera or Camera(600.0, 600.0, 319.5, 239.5, 640, 480, (-0.2, 0.05, 0.001, -0.001, 0.0))
    target = target or Target.default()
    rng = np.random.default_rng(seed)
    im = Imaging(blur=1.0, noise=2.0, supersample=supersample)

    def render(t):
        _, p, _, q, _ = sim.truth()
        Rbw = quat_to_matrix(q)
        R = Rbw.T
        tl = -R @ p
        left = render_target(camera, target, R, tl, imaging=im, rng=rng)
        right = render_target(camera, target, R, tl - np.array([baseline, 0, 0]), imaging=im, rng=rng)
        return left, right

    return render, camera
