# ---
# jupytext:
#   text_representation: {extension: .py, format_name: percent}
# ---
# %% [markdown]
# # Energy per frame
#
# Three kinds of figure, always labelled:
# - **measured**: NVML's total-energy counter on an NVIDIA GPU over runs of >= 3 s
#   (`studies/gpu_energy.py`, rows committed as `studies/results/gpu_*/energy_*.json`), idle power
#   apart; NVML's counter on H100-class parts integrates sampled power (Yang et al., SC24).
# - **modelled from a measured time**: a measured machine's power figure (its catalogue TDP) x
#   its measured time per frame (rows committed under `studies/results/`).
# - **modelled**: a catalogued processor's TDP x its roofline-predicted time.
# This VM has no RAPL (no /sys/class/powercap), so its CPU energy is not measured.
# Run: `python studies/energy_per_frame.py [OUT.json]`.

# %%
import json
import sys

from hpec.profiles import study
from hpec.profiles.catalogue import load_catalogue

cat = {p.key: p for p in load_catalogue()}
rows = study.merged_rows(study.DEFAULT_MERGE)
machines = study.measured_machines(rows, cat)
measured = study.energy_table(rows, machines)  # NVML rows among the merged GPU results
if measured:
    print(study.markdown(measured, ["machine", "backend", "workload", "impl", "energy_mj_per_frame", "average_power_w",
                                    "idle_power_w", "ms_mean", "modelled_mj_per_frame", "modelled_over_measured"]))
else:
    print("measured: no NVML energy rows among the merged results (run studies/gpu_energy.py on a GPU)")

# %%
costs = study.workload_costs()
comp = study.comparison_table(rows, costs, machines)
study.use_measured_energy(comp, measured)
out = []
for r in comp:
    if r["energy_mj_per_frame"]:
        kind = "measured" if r["energy_basis"] == study.NVML_BASIS else "modelled from a measured time"
        out.append({**r, "kind": kind})
        print(f"{kind:29s} {r['machine']:14s} {r['backend']:7s} {r['workload']:14s} "
              f"{r['measured_ms']:9.3f} ms  {r['energy_mj_per_frame']:10.2f} mJ/frame")

# %%
pred = study.prediction_table(costs, {k: study.catalogue_machine(p) for k, p in cat.items()}, "catalogue")
for w in ("stereo_sgm8", "ogrid_insert"):
    best = sorted((r for r in pred if r["workload"] == w and r["energy_mj_per_frame"]), key=lambda r: r["energy_mj_per_frame"])
    print(f"\n{w}: modelled energy per frame (TDP x roofline time), lowest first")
    print(study.markdown(best[:8], ["machine", "predicted_ms", "energy_mj_per_frame", "fps_per_w"]))
    out += [{**r, "kind": "modelled"} for r in best]

if len(sys.argv) > 1:
    json.dump(out + [{**r, "kind": "measured"} for r in measured], open(sys.argv[1], "w"), indent=1, default=str)
