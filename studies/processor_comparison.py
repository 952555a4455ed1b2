# ---
# jupytext:
#   text_representation: {extension: .py, format_name: percent}
# ---
# %% [markdown]
# # Processor comparison (Tweddle 2010, Table 4.2, regenerated)
#
# The catalogue (`hpec/profiles/catalogue/*.yaml`: every figure with its basis, datasheet,
# derived, assumed or unknown, and its source), peak FP32 throughput per watt, and each navigation
# kernel predicted on every processor from its cost model and the processor's roofline. Measured
# rows (this machine's, and the GPU rows committed under `studies/results/`) come from
# `hpec study`; this notebook shows the modelled side and runs in seconds.
# Run as a script: `python studies/processor_comparison.py [OUTDIR]`.

# %%
import sys
from pathlib import Path

from hpec.profiles import study
from hpec.profiles.catalogue import load_catalogue

cat = load_catalogue()
ptab = study.processor_table(cat)
print(study.markdown(ptab, ["processor", "class", "year", "peak_fp32_gflops", "peak_basis", "power_w", "power_basis",
                            "gflops_per_w"]))

# %% [markdown]
# ## Predicted frames per second per watt, per kernel (roofline lower bound on time, TDP)

# %%
costs = study.workload_costs()
pred = study.prediction_table(costs, {p.key: study.catalogue_machine(p) for p in cat}, "catalogue")
for w in costs:
    best = sorted((r for r in pred if r["workload"] == w and r.get("rank_fps_per_w")), key=lambda r: r["rank_fps_per_w"])
    print(f"\n{w}: {study.WORKLOADS[w]}")
    print(study.markdown(best[:5], ["machine", "predicted_ms", "bound", "fps_per_w", "rank_fps_per_w"]))

# %% [markdown]
# ## 2009 against today
# The best of the thesis' candidates against the best of today's embedded and space parts, by
# predicted SGM frames per second per watt.

# %%
sgm = {r["key"]: r for r in pred if r["workload"] == "stereo_sgm8"}
groups = {}
for p in cat:
    r = sgm[p.key]
    if r.get("fps_per_w"):
        groups.setdefault(p.group, []).append((r["fps_per_w"], p.name))
for g, v in groups.items():
    print(f"{g:16s} best: {max(v)[1]} ({max(v)[0]:.3g} fps/W)")

if len(sys.argv) > 1:
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    (out / "processors.md").write_text(study.markdown(ptab, list(ptab[0])))
    (out / "predictions.md").write_text(study.markdown(pred, list(pred[0])))
