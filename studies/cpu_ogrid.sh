#!/usr/bin/env bash
# The occupancy-insertion table on this machine's CPU (studies/results/README.md): each scene
# (synthetic room 5 cm, 3DMatch frame 0 5 cm with a 5 m range, OctoMap's laser scan 10 cm) on
# each backend in its own run, both layouts, OctoMap timed interleaved (each ratio measured in
# that run). Usage: studies/cpu_ogrid.sh OUTDIR
set -euo pipefail
out=${1:?usage: studies/cpu_ogrid.sh OUTDIR}
mkdir -p "$out/parts"
hpec=${HPEC:-.venv/bin/hpec}
for backend in taichi warp; do
  "$hpec" bench ogrid --scene synthetic --resolution 0.05 --layout both --backend "$backend" --repeats "${REPEATS:-15}" \
    --json "$out/parts/synthetic_$backend.json" > /dev/null
  "$hpec" bench ogrid --scene 3dmatch --resolution 0.05 --max-range 5 --layout both --backend "$backend" --repeats "${REPEATS:-15}" \
    --json "$out/parts/3dmatch_$backend.json" > /dev/null
  "$hpec" bench ogrid --scene scan --resolution 0.1 --layout both --backend "$backend" --repeats "${REPEATS:-15}" \
    --json "$out/parts/scan_$backend.json" > /dev/null
done
${PYTHON:-.venv/bin/python} studies/merge_rows.py "$out/parts" "$out/ogrid_cpu.json"
rm -r "$out/parts"
