"""Merge the benchmark row files under PARTS (every *.json, sorted by name) into OUT, as the
study scripts (cpu_stereo.sh, cpu_ogrid.sh) do after their runs.

Usage: python studies/merge_rows.py PARTS_DIR OUT.json
"""

import json
import sys
from pathlib import Path

from hpec import bench

if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python studies/merge_rows.py PARTS_DIR OUT.json")
    parts, out = Path(sys.argv[1]), Path(sys.argv[2])
    rows = [r for p in sorted(parts.glob("*.json")) for r in json.loads(p.read_text())]
    bench.write_rows(rows, out)
