#!/usr/bin/env bash
# One device call's share of studies/gpu_session.sh, everything it wrote packed into
# $OUT/NAME.tgz: the device tool brings back at most 8 files a call, and one verb alone can write
# more. Run on the device after the staging calls (../shared/device/stage-wheels.sh), carrying
# what the verbs need from .gpudata/ (studies/gpu_stage_data.sh):
#   call 1..N-1:  bash .gpu/pK/install.sh
#   call N:       source .gpu/pN/install.sh && HPEC_COMMIT=<sha> bash studies/gpu_call.sh a stereo energy memory localise
#   later calls:  HPEC_COMMIT=<sha> bash studies/gpu_call.sh b slam      (and so on, while the machine is warm)
# HPEC_COMMIT names the commit sent (the device's tree has no .git); HPEC_GPU_BACKENDS and
# HPEC_GPU_DEVICE pass through to gpu_session.sh. HPEC_CALL_LIMIT (seconds, default 540) stops the
# session early enough that what it wrote is still packed before the device tool's 600 s limit.
# Exit status: gpu_session.sh's (124 when HPEC_CALL_LIMIT stopped it).
set -uo pipefail
[ $# -ge 2 ] || { echo "usage: bash studies/gpu_call.sh NAME VERB..." >&2; exit 2; }
name=$1; shift
[[ $name =~ ^[A-Za-z0-9_.-]+$ ]] || { echo "gpu_call: NAME must be letters, digits, '.', '_' or '-', got '$name'" >&2; exit 2; }
out=${OUT:?gpu_call: OUT, the folder the device tool brings back, is not set}
export PYTHONPATH=/tmp/site:$PWD${PYTHONPATH:+:$PYTHONPATH}
if compgen -G ".gpudata/pyo/*.whl" > /dev/null && [ ! -d /tmp/site/pyoctomap ]; then
  mkdir -p /tmp/site && python3 -m zipfile -e .gpudata/pyo/*.whl /tmp/site   # OctoMap for the ogrid anchor
fi
export HPEC_DATA=${HPEC_DATA:-$PWD/.gpudata} HPEC_WARP_CACHE_DIR=${HPEC_WARP_CACHE_DIR:-/tmp/warpcache}
[ -f "$HPEC_DATA/euroc_640x480.npz" ] && export HPEC_STEREO_PAIR=${HPEC_STEREO_PAIR:-$HPEC_DATA/euroc_640x480.npz}
r=$(mktemp -d)
limit=${HPEC_CALL_LIMIT:-540}
[[ $limit =~ ^[0-9]+$ ]] && [ "$limit" -gt 0 ] || { echo "gpu_call: HPEC_CALL_LIMIT must be a positive whole number of seconds, got '$limit'" >&2; exit 2; }
timeout --signal=TERM --kill-after=10 "$limit" bash studies/gpu_session.sh "$r" "$@" 2>&1 | tee "$r/log.txt"
rc=${PIPESTATUS[0]}
tar czf "$out/$name.tgz" -C "$r" .
echo "gpu_call: $name.tgz ($(du -h "$out/$name.tgz" | cut -f1)), gpu_session.sh exit $rc"
exit "$rc"
