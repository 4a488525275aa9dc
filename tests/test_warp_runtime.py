"""Warp started quietly: the banner, module loads and the missing-driver warning hidden, errors shown."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from assembly_common import warp_runtime

ROOT = Path(__file__).resolve().parents[1]
NO_DRIVER = b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver. GPU execution will not be available.\n"


def _fake_init(text: bytes, error: Exception | None = None):
    def init():
        os.write(2, text)  # as Warp's native library does: below Python's sys.stderr
        if error is not None:
            raise error
    return init


def test_quiet_hides_only_the_expected_driver_warning(capfd, monkeypatch):
    monkeypatch.setattr(warp_runtime.wp, "init", _fake_init(NO_DRIVER + b"Warp error: something real\n"))
    warp_runtime.init_warp(verbose=False)
    err = capfd.readouterr().err
    assert "something real" in err
    assert "NVIDIA CUDA driver" not in err


def test_a_failing_start_shows_what_warp_said_and_raises(capfd, monkeypatch):
    monkeypatch.setattr(warp_runtime.wp, "init", _fake_init(b"cannot load warp.so: bad ELF\n", RuntimeError("no runtime")))
    with pytest.raises(RuntimeError, match="no runtime"):
        warp_runtime.init_warp(verbose=False)
    assert "bad ELF" in capfd.readouterr().err


@pytest.mark.parametrize("verbose", [False, True])
def test_a_script_start_is_quiet_unless_verbose(verbose, tmp_path):
    code = ("import warp as wp\n"
            "from assembly_common.warp_runtime import init_warp\n"
            f"init_warp({verbose})\n"
            "@wp.kernel\n"
            "def k(a: wp.array(dtype=float)):\n"
            "    a[wp.tid()] = 1.0\n"
            "a = wp.zeros(3, dtype=float, device='cpu')\n"
            "wp.launch(k, dim=3, inputs=[a], device='cpu')\n"
            "print('sum', float(a.numpy().sum()))\n")
    script = tmp_path / "start.py"  # Warp reads a kernel's source from its file
    script.write_text(code)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    out = p.stdout + p.stderr
    assert "sum 3.0" in out  # the kernel ran
    assert ("initialized" in out) == verbose  # Warp's banner ...
    assert ("load on device" in out) == verbose  # ... and its module-load line
    if not verbose:
        assert out.strip() == "sum 3.0"
