"""The studies/ notebooks (jupytext percent scripts) run top to bottom as scripts."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ["processor_comparison.py", "fiducial_pose_vs_pnp.py"]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name, tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "studies" / name), str(tmp_path / "out.json")], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip()
