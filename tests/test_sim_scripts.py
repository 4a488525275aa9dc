"""The simulator's entry points: simulate.py writes its files; replay turns a dataset into a recording."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def rrd_entities(path):
    """Entity paths in an .rrd, read back through the rerun CLI (also validates the file). ``python -m rerun``
    runs the CLI that rerun-sdk ships, whether or not the environment's ``bin`` is on PATH."""
    cli = [sys.executable, "-m", "rerun"]
    subprocess.run([*cli, "rrd", "verify", path], check=True, capture_output=True, timeout=120)
    return subprocess.run([*cli, "rrd", "print", path], check=True, capture_output=True, text=True, timeout=120).stdout


@pytest.mark.long
def test_simulate_script_writes_recording_plot_and_results(tmp_path):
    run = subprocess.run(
        [sys.executable, "scripts/simulate.py", "num_worlds=3", "duration_s=0.3", "record_worlds=2",
         f"hydra.run.dir={tmp_path}"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["worlds"] == 3 and res["frames"] == 30 and res["unstable"] == {}
    assert (tmp_path / "goal_distance.png").stat().st_size > 10_000
    assert len((tmp_path / "final_state.csv").read_text().splitlines()) == 4
    printed = rrd_entities(str(tmp_path / "simulation.rrd"))
    assert "worlds/world_0/active" in printed and "worlds/world_1/active" in printed
    assert "worlds/world_2" not in printed


def test_replay_dataset_to_rrd(tmp_path):
    from warp_assembly.demos.dataset import Demo, make_env_args, write_demos
    from warp_assembly.viz.rerun_log import demos_to_rrd

    T = 40
    demos = []
    for k in range(3):
        x = np.zeros((T + k, 7), dtype=np.float32)
        x[:, 2] = np.linspace(0.03, 0.0, T + k)
        x[:, 3] = 1.0
        z6 = np.zeros((T + k, 6), dtype=np.float32)
        demos.append(Demo(x=x, x_dot=z6, f_h=z6, t=np.arange(T + k) * 0.01,
                          meta={"task": "peg_in_hole", "start_pose": x[0], "seed": k, "success": True}))
    path = tmp_path / "d.h5"
    write_demos(path, demos, make_env_args("peg_in_hole", {"mass": 0.1}))
    out = demos_to_rrd(str(path), str(tmp_path / "r.rrd"), [0, 2], None, None, None)
    printed = rrd_entities(out)
    assert "worlds/demo_0/active" in printed and "worlds/demo_2/active" in printed
    assert "demo_1/active" not in printed
