# ---
# jupytext:
#   text_representation: {extension: .py, format_name: percent}
# ---
# %% [markdown]
# # Exterior orientation against OpenCV's PnP solvers on identical detections
#
# 1000 random views (0.3-3 m, +-60 deg off axis, any roll, all four markers inside the
# 640x480 image of the documented test camera, f = 600 px); detections are the rings' imaged
# area centroids (what the detector measures) plus Gaussian noise of 0.05 px, the detector's
# measured centre accuracy at 1 m. Our pose: homography start, Haralick iteration, Gauss-Newton,
# centroid-bias correction. OpenCV: IPPE, SQPNP and ITERATIVE on the same centres.
# Run: `python studies/fiducial_pose_vs_pnp.py [OUT.json]`.

# %%
import json
import sys

import cv2
import numpy as np

from fiducial_nav.camera import Camera
from fiducial_nav.mekf import log_so3
from fiducial_nav.pose import estimate_pose, outline_centroids
from fiducial_nav.scenarios import random_view
from fiducial_nav.target import Target

cam = Camera(600.0, 600.0, 319.5, 239.5, 640, 480, (-0.2, 0.05, 0.001, -0.001, 0.0))
tgt = Target.default()
rng = np.random.default_rng(2010)
N, NOISE = 1000, 0.05
methods = {"IPPE": cv2.SOLVEPNP_IPPE, "SQPNP": cv2.SOLVEPNP_SQPNP, "ITERATIVE": cv2.SOLVEPNP_ITERATIVE}
err = {k: {"pos": [], "att": []} for k in ["hpec", *methods]}
for _ in range(N):
    R, t = random_view(rng, camera=cam, target=tgt)
    c = outline_centroids(cam, tgt, R, t) + rng.normal(0, NOISE, (4, 2))
    p = estimate_pose(c, cam, tgt)
    err["hpec"]["pos"].append(np.linalg.norm(p.t - t))
    err["hpec"]["att"].append(np.degrees(np.linalg.norm(log_so3(R.T @ p.R))))
    for name, flag in methods.items():
        ok, rv, tv = cv2.solvePnP(tgt.points, c, cam.K, cam.dist_array, flags=flag)
        Rm = cv2.Rodrigues(rv)[0]
        err[name]["pos"].append(np.linalg.norm(tv.ravel() - t))
        err[name]["att"].append(np.degrees(np.linalg.norm(log_so3(R.T @ Rm))))

# %%
rows = []
for name, e in err.items():
    pos, att = np.array(e["pos"]), np.array(e["att"])
    ratio = np.array(err["hpec"]["pos"]) / pos
    rows.append({"method": name, "poses": N, "noise_px": NOISE, "pos_mean_mm": 1e3 * pos.mean(),
                 "pos_median_mm": 1e3 * np.median(pos), "att_mean_deg": att.mean(), "att_median_deg": np.median(att),
                 "hpec_over_this_pos_median": float(np.median(ratio)), "hpec_better_share": float(np.mean(ratio <= 1))})
for r in rows:
    print(" | ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()))
if len(sys.argv) > 1:
    json.dump(rows, open(sys.argv[1], "w"), indent=1)
