# ---
# jupytext:
#   text_representation: {extension: .py, format_name: percent}
# ---
# %% [markdown]
# # The thesis' chapter 3 experiments, reproduced on synthetic sequences
#
# Camera: 640x480, f = 600 px (a 1/3" sensor with 6 um pixels behind a 3.6 mm lens, within the
# uEye LE's 2-5 mm lens range), mild barrel distortion (k1 = -0.2). Target: the default CCC
# target (`fiducial_nav.target.Target.default()`). Sequences at 10 Hz.
#
# 1. Exterior-orientation error per frame with 2 against 50 Haralick iterations per frame on the
#    thesis' Table 3.6 manoeuvres (Fig 3-14/3-15, 3-21/3-22), frames rendered with blur 1 px and
#    noise sigma 2 DN and detected.
# 2. A 10 cm outlier injected at t = 20.77 s and its Mahalanobis distance (Fig 3-16, 3-33).
# 3. Monte Carlo accuracy (mean error) and precision (standard deviation) of position and
#    attitude against range and off-axis angle (Table 3.9), rendered frames.
# 4. Per-stage execution time (Table 3.8): `hpec bench fiducial` (see studies/results/).
#
# Run: `python studies/fiducial_experiments.py [OUT.json] [--quick]`.

# %%
import json
import math
import sys

import numpy as np

from fiducial_nav.camera import Camera
from fiducial_nav.detect import detect
from fiducial_nav.mekf import MEKF, log_so3
from fiducial_nav.pose import estimate_pose
from fiducial_nav.render import Imaging, look_at, render_target
from fiducial_nav.target import Target
from fiducial_nav.track import scenario_truth

QUICK = "--quick" in sys.argv
cam = Camera(600.0, 600.0, 319.5, 239.5, 640, 480, (-0.2, 0.05, 0.001, -0.001, 0.0))
tgt = Target.default()
rng = np.random.default_rng(2010)
IM = Imaging(blur=1.0, noise=2.0, supersample=2 if QUICK else 4)
results = {}


def att_err(Ra, Rb):
    return math.degrees(float(np.linalg.norm(log_so3(Ra.T @ Rb))))


# %% [markdown]
# ## 1. 2 against 50 iterations per frame

# %%
dur = 3.0 if QUICK else 20.0
for name in ("approach", "lateral", "rotation"):
    ts, truth = scenario_truth(name, dur)
    imgs = [render_target(cam, tgt, R, t, imaging=IM, rng=rng) for R, t in truth]
    dets = [detect(im, tgt) for im in imgs]
    row = {}
    for iters in (2, 50):
        for refine in (0, 4):  # 0: Haralick's iteration alone, as the thesis ran it; 4: with Gauss-Newton
            warm, pe, ae = None, [], []
            for (R, t), d in zip(truth, dets):
                if not d.ok:
                    continue
                p = estimate_pose(d.centres, cam, tgt, warm=warm, max_iterations=iters, refine_steps=refine,
                                  second_minimum=warm is None)
                warm = (p.R, p.t)
                pe.append(np.linalg.norm(p.t - t))
                ae.append(att_err(R, p.R))
            row[f"{iters}_it_gn{refine}"] = {"pos_rms_mm": 1e3 * float(np.sqrt(np.mean(np.square(pe)))),
                                             "att_rms_deg": float(np.sqrt(np.mean(np.square(ae)))), "frames": len(pe)}
    results[f"iterations_{name}"] = row
    print(f"{name:9s} " + " | ".join(f"{k}: {v['pos_rms_mm']:.3f} mm {v['att_rms_deg']:.3f} deg" for k, v in row.items())
          + f" ({len(pe)} frames)")

# %% [markdown]
# ## 2. The 10 cm outlier at t = 20.77 s
# Measurements from the rendered approach sequence's detections (30 s at 10 Hz; the outlier
# lands on the frame nearest 20.77 s); the filter's Mahalanobis distance sqrt(NIS) per frame.

# %%
T = 30.0
ts, truth = scenario_truth("lateral", T)
k_out = int(round(20.77 * 10))
f = MEKF()
maha, status = [], []
warm = None
for k, (t, (R, p)) in enumerate(zip(ts, truth)):
    if QUICK and abs(k - k_out) > 15:
        continue  # quick: only the frames around the outlier
    d = detect(render_target(cam, tgt, R, p, imaging=IM, rng=rng), tgt)
    pose = estimate_pose(d.centres, cam, tgt, warm=warm, max_iterations=2, second_minimum=warm is None)
    warm = (pose.R, pose.t)
    meas_t = pose.t + (np.array([0.1, 0, 0]) if k == k_out else 0)
    r = f.update(pose.R, meas_t) if not f.initialised else f.step(0.1, (pose.R, meas_t))
    maha.append((float(t), r.mahalanobis))
    status.append(r.status)
at = [m for (t, m), s in zip(maha, status) if abs(t - k_out / 10) < 1e-9][0]
others = [m for (t, m), s in zip(maha, status) if abs(t - k_out / 10) > 1e-9 and math.isfinite(m)]
results["outlier"] = {"t": k_out / 10, "mahalanobis_at_outlier": at, "status": status[[t for t, _ in maha].index(k_out / 10)],
                      "mahalanobis_others_max": max(others), "mahalanobis_others_median": float(np.median(others)),
                      "gate": math.sqrt(f.params.gate)}
print(f"outlier at {k_out / 10} s: Mahalanobis {at:.1f} ({results['outlier']['status']}); other frames median "
      f"{np.median(others):.2f}, max {max(others):.2f}; gate {math.sqrt(f.params.gate):.2f}")

# %% [markdown]
# ## 3. Accuracy and precision against range and off-axis angle (Table 3.9)

# %%
trials = 5 if QUICK else 40
table = []
for rng_m in (0.5, 1.0, 2.0, 3.0):
    for ang in (0, 30, 60):
        if rng_m == 3.0 and ang == 60:
            continue  # outside the detection envelope (rings ~1 px wide)
        pe, ae, found = [], [], 0
        for _ in range(trials):
            a = math.radians(ang)
            R, t = look_at([rng_m * math.sin(a), rng.uniform(-0.02, 0.02), -rng_m * math.cos(a)])
            d = detect(render_target(cam, tgt, R, t, imaging=IM, rng=rng), tgt)
            if not d.ok:
                continue
            found += 1
            p = estimate_pose(d.centres, cam, tgt)
            pe.append(p.t - t)
            ae.append(att_err(R, p.R))
        pe = np.array(pe)
        table.append({"range_m": rng_m, "off_axis_deg": ang, "detected": f"{found}/{trials}",
                      "pos_mean_err_mm": 1e3 * float(np.linalg.norm(pe.mean(axis=0))),
                      "pos_std_mm": 1e3 * float(np.sqrt(np.sum(pe.var(axis=0)))),
                      "att_mean_err_deg": float(np.mean(ae)), "att_std_deg": float(np.std(ae))})
results["accuracy"] = table
print("| range m | off-axis deg | detected | position bias mm | position std mm | attitude mean deg | attitude std deg |")
print("|---|---|---|---|---|---|---|")
for r in table:
    print(f"| {r['range_m']} | {r['off_axis_deg']} | {r['detected']} | {r['pos_mean_err_mm']:.3f} | {r['pos_std_mm']:.3f} | "
          f"{r['att_mean_err_deg']:.3f} | {r['att_std_deg']:.3f} |")

# %%
args = [a for a in sys.argv[1:] if a != "--quick"]
if args:
    json.dump(results, open(args[0], "w"), indent=1, default=float)
