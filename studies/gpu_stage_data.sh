#!/usr/bin/env bash
# Stage the data the GPU session needs into .gpudata/ (git-ignored), to carry beside .gpu/p3:
# EuRoC, 3DMatch and OctoMap's laser scan from ../shared/data, the rectified EuRoC pair (studies/gpu_stereo.py
# --save-pair) and pyoctomap's cp312 wheel (the device's python is 3.12). Prints what the last
# staging call would carry against the device tool's 64 MiB.
#   usage (project root, after scripts/setup.sh and ../shared/device/stage-wheels.sh):
#     bash studies/gpu_stage_data.sh
set -euo pipefail
root=$(git rev-parse --show-toplevel)
cd "$root"
shared=${HPEC_DATA:-$root/../shared/data}
for d in euroc_v1_01 rgbd_3dmatch; do
  [ -d "$shared/$d" ] || { echo "gpu_stage_data: $shared/$d not found (set HPEC_DATA)" >&2; exit 1; }
done
grep -qxF "/.gpudata/" .git/info/exclude 2>/dev/null || echo "/.gpudata/" >> .git/info/exclude
rm -rf .gpudata
mkdir -p .gpudata/pyo
cp -r "$shared/euroc_v1_01" "$shared/rgbd_3dmatch" .gpudata/
mkdir -p .gpudata/octomap && cp "$shared/octomap/scan.dat.bz2" .gpudata/octomap/
HPEC_DATA=$shared .venv/bin/python studies/gpu_stereo.py --save-pair .gpudata/euroc_640x480.npz
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 -d .gpudata/pyo pyoctomap 2> >(grep -v '^WARNING: Location' >&2)
total=$(du -cb .gpudata .gpu/p3 2>/dev/null | tail -1 | cut -f1)
tree=$(git ls-files -z | xargs -0 du -cb | tail -1 | cut -f1)
echo "gpu_stage_data: .gpudata $(du -sh .gpudata | cut -f1); with .gpu/p3 and the tree $(( (total + tree) / 1048576 )) MiB of 64"
