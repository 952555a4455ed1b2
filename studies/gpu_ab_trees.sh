#!/usr/bin/env bash
# The SLAM pipeline (hpec bench slam --pipeline, Taichi by default) timed on several source trees
# in one device lease, alternated round by round so that the pair's noise shows beside the
# difference: an old commit (git archive into a folder carried to the device) against the tree
# sent, or a tree with one setting changed (a copy patched on the device).
#   usage: bash studies/gpu_ab_trees.sh OUT ROUNDS LAYOUTS NAME=DIR...
# LAYOUTS: "sparse", "box" or "sparse box" (the unbounded map, hpec slam's default, or
# --pipeline-bounds auto). Writes OUT/ab_<layout>_<NAME>_<round>.json and prints each run's
# end-to-end frames/s and the stage medians. Each row's commit is its tree's NAME (HPEC_COMMIT),
# so name a tree by its commit: c73ac23=.base8 0bf286e=. 0bf286e+cuda-graph=/tmp/patched.
# HPEC_DATA, HPEC_GPU_BACKENDS (default taichi) and HPEC_GPU_DEVICE (default cuda) as in
# gpu_session.sh; the device's PYTHONPATH keeps its staged site (each tree's entry put first).
set -uo pipefail
[ $# -ge 4 ] || { echo "usage: bash studies/gpu_ab_trees.sh OUT ROUNDS LAYOUTS NAME=DIR..." >&2; exit 2; }
out=$1 rounds=$2 layouts=$3; shift 3
[[ $rounds =~ ^[1-9][0-9]*$ ]] || { echo "gpu_ab_trees: ROUNDS must be a positive whole number, got '$rounds'" >&2; exit 2; }
for l in $layouts; do
  [[ $l == sparse || $l == box ]] || { echo "gpu_ab_trees: a layout is sparse or box, got '$l'" >&2; exit 2; }
done
for t in "$@"; do
  [[ $t =~ ^[A-Za-z0-9_.+-]+=.+$ ]] && [ -d "${t#*=}/hpec" ] ||
    { echo "gpu_ab_trees: each tree is NAME=DIR with DIR/hpec present, got '$t'" >&2; exit 2; }
done
mkdir -p "$out"
status=0
for r in $(seq "$rounds"); do
  for l in $layouts; do
    bounds=(); [ "$l" = box ] && bounds=(--pipeline-bounds auto)
    for t in "$@"; do
      name=${t%%=*} dir=$(cd "${t#*=}" && pwd)
      for be in ${HPEC_GPU_BACKENDS:-taichi}; do
        f="$out/ab_${l}_${name}_${be}_$r.json"
        (cd "$dir" && HPEC_COMMIT=$name PYTHONPATH=$dir:${PYTHONPATH:-} python3 -m hpec.cli bench slam --backend "$be" \
          --device "${HPEC_GPU_DEVICE:-cuda}" --no-icp --repeats 3 --min-time 0 \
          --pipeline "$HPEC_DATA/euroc_v1_01" "${bounds[@]}" --json "$f" > "$f.log" 2>&1) || { status=1; tail -3 "$f.log"; continue; }
        python3 - "$f" "$name" "$l" "$be" "$r" <<'P'
import json, sys
f, name, layout, be, r = sys.argv[1:]
data = json.load(open(f))
rows = {(x["impl"], x["metric"]): x["value"] for x in data if x["kernel"] == "slam_pipeline"}
loc = " ".join(f"{x['impl']} {x['value']:.3f}" for x in data if x["kernel"] == "slam_localise" and x["metric"] == "ms_median")
stages = " ".join(f"{s} {rows[(s, 'ms_median')]:.3f}" for s in ("stereo", "points", "localise", "integrate", "field", "plan")
                  if (s, "ms_median") in rows)
print(f"round {r} {layout} {be} {name}: {rows[('end_to_end', 'frames_per_s')]:.1f} fps, total median "
      f"{rows[('total', 'ms_median')]:.3f} ms | {stages} | 3DMatch localise ms: {loc}", flush=True)
P
      done
    done
  done
done
exit $status
