#!/usr/bin/env bash
# Measure the roofline ceilings (STREAM triad/copy GB/s, FMA-chain GFLOP/s) of one device for
# Taichi and Warp, each backend in its own process (Taichi keeps one arch per process), each
# against the numpy reference on the host CPU, timed in the same run.
# Usage: studies/ceilings.sh OUTDIR [DEVICE]   (DEVICE: cuda (default) or cpu; from the project
# root, with taichi + warp importable)
# Where the tree has no .git (the device tool sends files only), set HPEC_COMMIT=<sha> first.
# Writes OUTDIR/info.json, OUTDIR/ceilings.json (all rows), OUTDIR/ceilings.md and a log.
set -euo pipefail
out=${1:?usage: studies/ceilings.sh OUTDIR [DEVICE]}
device=${2:-cuda}
mkdir -p "$out/parts"
py=${PYTHON:-python3}
export PYTHONUNBUFFERED=1
"$py" -m hpec.cli info --json > "$out/info.json"
for backend in taichi warp; do
  for op in triad copy; do
    "$py" -m hpec.cli bench stream --op "$op" --backend "$backend" --device "$device" \
      --repeats 30 --min-time 1 --json "$out/parts/stream_${op}_${backend}.json"
  done
  "$py" -m hpec.cli bench peak --backend "$backend" --device "$device" \
    --repeats 30 --min-time 1 --json "$out/parts/peak_${backend}.json"
done
"$py" - "$out" <<'PY'
import json, sys
from pathlib import Path
from hpec import bench
out = Path(sys.argv[1])
rows = [r for p in sorted((out / "parts").glob("*.json")) for r in json.loads(p.read_text())]
bench.write_rows(rows, out / "ceilings.json")
(out / "ceilings.md").write_text(bench.markdown(rows, metrics=["ms_median", "bandwidth", "throughput", "first_call_time", "init_time"]))
PY
rm -r "$out/parts"
cat "$out/ceilings.md"
