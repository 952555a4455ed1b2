#!/usr/bin/env bash
# Measure the roofline ceilings (STREAM triad/copy GB/s, FMA-chain GFLOP/s) on a CUDA GPU for
# Taichi and Warp, each backend in its own process (Taichi keeps one arch per process).
# Usage: studies/gpu_ceilings.sh OUTDIR      (run from the project root, taichi + warp importable)
# Writes OUTDIR/info.json, OUTDIR/ceilings.json (all rows), OUTDIR/ceilings.md and a log.
set -euo pipefail
out=${1:?usage: studies/gpu_ceilings.sh OUTDIR}
mkdir -p "$out/parts"
py=${PYTHON:-python3}
export PYTHONUNBUFFERED=1
"$py" -m hpec.cli info --json > "$out/info.json"
for backend in taichi warp; do
  for op in triad copy; do
    "$py" -m hpec.cli bench stream --op "$op" --backend "$backend" --device cuda \
      --repeats 30 --min-time 1 --json "$out/parts/stream_${op}_${backend}.json"
  done
  "$py" -m hpec.cli bench peak --backend "$backend" --device cuda \
    --repeats 30 --min-time 1 --json "$out/parts/peak_${backend}.json"
done
"$py" - "$out" <<'PY'
import json, sys
from pathlib import Path
from hpec import bench
out = Path(sys.argv[1])
rows = [r for p in sorted((out / "parts").glob("*.json")) for r in json.loads(p.read_text())]
bench.write_rows(rows, out / "ceilings.json")
(out / "ceilings.md").write_text(bench.markdown(rows, metrics=["time", "bandwidth", "throughput", "first_call_time", "init_time"]))
PY
rm -r "$out/parts"
cat "$out/ceilings.md"
