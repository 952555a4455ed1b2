# ---
# jupytext:
#   text_representation: {extension: .py, format_name: percent}
# ---
# %% [markdown]
# # Energy per frame
#
# Three kinds of figure, always labelled:
# - **measured**: NVML's total-energy counter on an NVIDIA GPU over runs of >= 3 s
#   (`studies/gpu_energy.py`, rows committed as `studies/results/energy_*.json`), idle power
#   apart; NVML's counter on H100-class parts integrates sampled power (Yang et al., SC24).
# - **modelled from a measured time**: a measured machine's power figure (its catalogue TDP) x
#   its measured time per frame (rows committed under `studies/results/`).
# - **modelled**: a catalogued processor's TDP x its roofline-predicted time.
# This VM has no RAPL (no /sys/class/powercap), so its CPU energy is not measured.
# Run: `python studies/energy_per_frame.py [OUT.json]`.

# %%
import json
import sys
from pathlib import Path

from hpec.profiles import study
from hpec.profiles.catalogue import load_catalogue

ROOT = Path(__file__).resolve().parents[1]
measured = []
for f in sorted((ROOT / "studies" / "results").glob("energy_*.json")):
    measured += [r for r in json.loads(f.read_text()) if r["metric"] in ("energy_per_frame", "idle_power")]
if measured:
    for r in measured:
        print(f"measured  {r['device_name']:24s} {r['backend']:7s} {r['impl']:22s} {r['metric']:17s} {r['value']:.3f} {r['unit']}")
else:
    print("measured: no NVML energy rows committed yet (run studies/gpu_energy.py on a GPU)")

# %%
cat = {p.key: p for p in load_catalogue()}
rows = study.merged_rows(study.DEFAULT_MERGE)
machines = study.measured_machines(rows, cat)
costs = study.workload_costs()
comp = study.comparison_table(rows, costs, machines)
out = []
for r in comp:
    if r["energy_mj_per_frame"]:
        out.append({**r, "kind": "modelled from a measured time"})
        print(f"modelled from measured time  {r['machine']:14s} {r['backend']:7s} {r['workload']:14s} "
              f"{r['measured_ms']:9.3f} ms  {r['energy_mj_per_frame']:10.2f} mJ/frame (TDP x time)")

# %%
pred = study.prediction_table(costs, {k: study.catalogue_machine(p) for k, p in cat.items()}, "catalogue")
for w in ("stereo_sgm8", "ogrid_insert"):
    best = sorted((r for r in pred if r["workload"] == w and r["energy_mj_per_frame"]), key=lambda r: r["energy_mj_per_frame"])
    print(f"\n{w}: modelled energy per frame (TDP x roofline time), lowest first")
    print(study.markdown(best[:8], ["machine", "predicted_ms", "energy_mj_per_frame", "fps_per_w"]))
    out += [{**r, "kind": "modelled"} for r in best]

if len(sys.argv) > 1:
    json.dump(out + measured, open(sys.argv[1], "w"), indent=1, default=str)
