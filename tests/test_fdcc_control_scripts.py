"""Smoke runs of the control experiment scripts (Fig. 5.15-5.19): each writes results.json, a CSV and its PNG."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {
    "exp_fig5_15_waypoints.py": ("fig5_15.png", "paths.csv"),
    "exp_fig5_16_tracking.py": ("fig5_16.png", "tracking.csv"),
    "exp_fig5_17_singularity.py": ("fig5_17.png", "joints.csv"),
    "exp_fig5_18_sliding.py": ("fig5_18.png", "forces.csv"),
    "exp_fig5_19_compliance.py": ("fig5_19.png", "compliance.csv"),
    "exp_stability_map.py": ("stability_map.png", "stability.csv", "classes.csv"),
}


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_experiment_script_smoke(script, tmp_path):
    extra = ["mappings=[fd,dls]"] if "5_17" in script else []
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / script), "smoke=true", f"hydra.run.dir={tmp_path}",
                           *extra], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads((tmp_path / "results.json").read_text())
    assert results
    for name in SCRIPTS[script]:
        assert (tmp_path / name).stat().st_size > 0
    if "5_16" in script:  # higher k_p tracks the moving target more closely (the IK-solver limit)
        rms = [results[k]["rms_translation_m"] for k in sorted(results, key=lambda k: float(k.split("=")[1]))]
        assert all(a > b for a, b in zip(rms, rms[1:]))
