"""Every command in README.md, docs/*.md and the scripts' docstrings runs, at smoke size.

The commands are collected from the documents themselves (tests/doc_commands.py), so a new documented
command is tested without touching this file; one that cannot run here must be listed in
``doc_commands.CANNOT_RUN`` with its reason (those are reported as skipped). All smoke runs happen in one
subprocess, one after another, in process (torch, Warp and Hydra import once), ordered so that the runs
that make a checkpoint and two sweep folders come first.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import doc_commands as dc  # noqa: E402

COMMANDS = dc.collect()


def test_documented_commands_are_collected_and_classified():
    texts = [c.text for c in COMMANDS]
    assert len(COMMANDS) >= 60, texts
    # the reproducer, from the README and the script's docstring
    assert "python scripts/record_demos.py task=peg_in_hole operator=hasty" in texts
    fx = dc.Fixtures(Path("/d.hdf5"), Path("/run"), Path("/sweep"), Path("/memory_sweep"), Path("/tmp"))
    runnable = 0
    for i, c in enumerate(COMMANDS):
        try:
            argv = dc.smoke(c, fx, i)
        except dc.CannotRun:
            continue
        runnable += 1
        joined = " ".join(argv)
        assert "<" not in joined and "..." not in joined and "CHECKPOINT" not in joined, (c, argv)
        assert not any(a.startswith("data/") or "=data/" in a for a in argv), (c, argv)  # never the real data/
    assert runnable >= 50
    for pattern in dc.CANNOT_RUN:  # no stale exemptions
        assert any(dc.cannot_run_reason(t) and __import__("re").search(pattern, t) for t in texts), pattern


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("doc_commands")
    jobs, seen, fx = dc.build_jobs(tmp, COMMANDS)
    jobs_path, results_path = tmp / "jobs.json", tmp / "results.json"
    jobs_path.write_text(json.dumps(jobs))
    proc = subprocess.run([sys.executable, str(Path(dc.__file__)), str(jobs_path), str(results_path)],
                          cwd=tmp, capture_output=True, text=True, timeout=1500,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join([str(dc.ROOT), os.environ.get("PYTHONPATH", "")])})
    assert results_path.exists(), proc.stderr[-4000:]
    done = {r["index"]: r for r in json.loads(results_path.read_text())}
    assert proc.returncode == 0, proc.stderr[-4000:]
    for f in jobs[:3]:  # the producers: every later command needs them
        assert done[f["index"]]["ok"], done[f["index"]]["error"]
    return done, seen, fx


@pytest.mark.long
@pytest.mark.parametrize("i", range(len(COMMANDS)), ids=[f"{c.source}:{c.text[:70]}" for c in COMMANDS])
def test_documented_command_runs(results, i):
    command = COMMANDS[i]
    reason = dc.cannot_run_reason(command.text)
    if reason:
        pytest.skip(f"listed as not runnable: {reason}")
    done, seen, fx = results
    argv = dc.smoke(command, fx, i)
    r = done[seen[dc.job_key(argv, fx)]]
    assert r["ok"], f"{command.source}: {command.text}\nran as: {' '.join(r['argv'])}\n{r['error']}"
    wrong = dc.known_value(r["argv"], r["last_line"])
    assert wrong is None, f"{command.source}: {command.text}\nran as: {' '.join(r['argv'])}\n{wrong}"
