"""Example user program: hold a relative position to the CCC target with a PD controller.

The left camera's frames go through the fiducial pipeline (detect -> pose -> MEKF); the chaser's
position in the target frame is -Rᵀt from the filtered pose, its velocity -Rᵀv; a PD law on the
error to GOAL gives an inertial force (the target frame is the inertial frame in the simulation).
Run: goggles run fiducial_nav/goggles/examples/hold_position.py --optics render-sim --spheres sim
"""

import numpy as np

GOAL = np.array([0.0, 0.0, -1.0])  # the chaser's position in the target's frame, m
KP, KD = 1.0, 3.0  # N/m, N s/m (a 4.3 kg satellite: ~0.5 rad/s, damping ~0.7)


def init(ctx):
    from fiducial_nav.target import Target
    from fiducial_nav.track import Tracker

    ctx.state["tracker"] = Tracker(ctx.camera, Target.default())
    ctx.state["errors"] = []


def step(ctx, frame):
    tr = ctx.state["tracker"]
    tr.step(frame.left, frame.tick)
    f = tr.filter
    if not f.initialised:
        return None
    pos = -f.R.T @ f.p
    vel = -f.R.T @ f.v
    ctx.state["errors"].append(float(np.linalg.norm(pos - GOAL)))
    return "force_inertial", KP * (GOAL - pos) - KD * vel


def finish(ctx):
    e = ctx.state["errors"]
    if e:
        print(f"hold_position: distance to the goal {e[0]:.3f} m at the first fix, {e[-1]:.3f} m at the end")
