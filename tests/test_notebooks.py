"""The studies/ notebooks (jupytext percent scripts) run top to bottom as scripts."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ["processor_comparison.py", "fiducial_pose_vs_pnp.py", "fiducial_experiments.py --quick",
             "stereo_characterisation.py --quick", "energy_per_frame.py"]


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name, tmp_path):
    script, *flags = name.split()
    r = subprocess.run([sys.executable, str(ROOT / "studies" / script), str(tmp_path / "out.json"), *flags], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip()
