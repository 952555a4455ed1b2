#!/usr/bin/env bash
# The stereo benchmark table on this machine's CPU: SGM (8 and 4 paths) and BM against OpenCV
# StereoBM / StereoSGBM (HH, SGBM, 3WAY) on all five pairs, 64 disparities, each backend in its
# own run (each ratio measured in that run). Usage: studies/cpu_stereo.sh OUTDIR
set -euo pipefail
out=${1:?usage: studies/cpu_stereo.sh OUTDIR}
mkdir -p "$out/parts"
hpec=${HPEC:-.venv/bin/hpec}
for backend in taichi warp; do
  "$hpec" bench stereo --scene all --method sgm --paths 8 --backend "$backend" --repeats 5 --min-time 0 --warmup 1 \
    --json "$out/parts/sgm8_$backend.json" > /dev/null
  "$hpec" bench stereo --scene all --method sgm --paths 4 --backend "$backend" --repeats 5 --min-time 0 --warmup 1 \
    --json "$out/parts/sgm4_$backend.json" > /dev/null
  "$hpec" bench stereo --scene all --method bm --backend "$backend" --repeats 5 --min-time 0 --warmup 1 \
    --json "$out/parts/bm_$backend.json" > /dev/null
done
${PYTHON:-.venv/bin/python} studies/merge_rows.py "$out/parts" "$out/stereo_cpu.json"
rm -r "$out/parts"
