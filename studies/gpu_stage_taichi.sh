#!/usr/bin/env bash
# Stage taichi alone for the GPU machine: ../shared/device/stage-wheels.sh without warp-lang, so
# the whole of it fits one device call (~37 MB, one part) beside the data. For Taichi-only leases
# (HPEC_GPU_BACKENDS=taichi); then, on the device:  source DEST/p1/install.sh && <command>
#   usage: bash studies/gpu_stage_taichi.sh [DEST]      (default .gputi, git-ignored by the script)
set -euo pipefail
root=$(git rev-parse --show-toplevel)
src=$root/../shared/device/stage-wheels.sh
[ -f "$src" ] || { echo "gpu_stage_taichi: $src not found" >&2; exit 1; }
tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
sed -e 's/"taichi==\$TAICHI" "warp-lang==\$WARP" dill/"taichi==$TAICHI" dill/' \
    -e 's/taichi \$TAICHI + warp-lang \$WARP/taichi $TAICHI/g' "$src" > "$tmp"
grep -q '"taichi==$TAICHI" dill' "$tmp" || {
  echo "gpu_stage_taichi: the package list in $src changed; update this script's edit" >&2; exit 1; }
PART_MB=${PART_MB:-60} bash "$tmp" "${1:-.gputi}"
