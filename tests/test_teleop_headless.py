"""The teach device without a display: where the live view goes, the terminal's key map and status,
and the real script driven through a pseudo-terminal (keys in, status out, quit, results.json)."""

import fcntl
import io
import json
import os
import pty
import re
import select
import socket
import struct
import subprocess
import sys
import termios
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import torch

from warp_assembly.demos.dataset import load_demos
from warp_assembly.demos.teach_device import KEYMAP, KeyboardDevice, SpaceMouseDevice, TeachDeviceModel, controls_help
from warp_assembly.demos.teleop import DemoOutcome, TerminalStatus, status_line
from warp_assembly.viz.live_view import (
    DisplayProbe,
    close_live_view,
    display_reachable,
    find_viewer_executable,
    free_port,
    open_live_view,
    port_open,
    probe_display,
)

ROOT = Path(__file__).resolve().parents[1]
HEADLESS = DisplayProbe(display=False, executable=None, reason="no display (test)")


# ---------------------------------------------------------------- what can be shown


def test_viewer_executable_is_found_beside_python_when_not_on_path(tmp_path):
    bin_dir = tmp_path / "venv" / "bin"
    bin_dir.mkdir(parents=True)
    python = bin_dir / "python"
    python.write_text("")
    assert find_viewer_executable(which=lambda name: None, python=os.fspath(python)) is None
    viewer = bin_dir / "rerun"
    viewer.write_text("#!/bin/sh\n")
    viewer.chmod(0o644)
    assert find_viewer_executable(which=lambda name: None, python=os.fspath(python)) is None  # not executable
    viewer.chmod(0o755)
    assert find_viewer_executable(which=lambda name: None, python=os.fspath(python)) == os.fspath(viewer)
    assert find_viewer_executable(which=lambda name: "/on/path/rerun", python=os.fspath(python)) == "/on/path/rerun"


def test_display_probe_asks_the_display_server(tmp_path):
    # Wayland: a socket that accepts connections (as a compositor's does) counts, a missing one does not
    path = tmp_path / "wayland-test"
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as server:
        server.bind(os.fspath(path))
        server.listen()
        assert display_reachable({"WAYLAND_DISPLAY": os.fspath(path)}) == ""
        assert display_reachable({"WAYLAND_DISPLAY": "wayland-test", "XDG_RUNTIME_DIR": os.fspath(tmp_path)}) == ""
    path.unlink()
    assert "no Wayland compositor" in display_reachable({"WAYLAND_DISPLAY": os.fspath(path)})
    # X over TCP (ssh -X gives DISPLAY=localhost:10.0, port 6010): the display number picks the port
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        number = server.getsockname()[1] - 6000
        assert display_reachable({"DISPLAY": f"127.0.0.1:{number}.0"}) == ""
    assert f"port {6000 + number}" in display_reachable({"DISPLAY": f"127.0.0.1:{number}.0"})  # a stale DISPLAY
    assert "not of the form" in display_reachable({"DISPLAY": "nonsense"})
    assert "unset" in display_reachable({})

    none = probe_display(env={}, platform="linux", executable="/x/rerun")
    assert not none.display and not none.native_possible and "DISPLAY" in none.reason
    x11 = probe_display(env={"DISPLAY": ":0"}, platform="linux", executable="/x/rerun", reachable=lambda env: "")
    assert x11.display and x11.native_possible and x11.reason == ""
    stale = probe_display(env={"DISPLAY": ":0"}, platform="linux", executable="/x/rerun", reachable=lambda env: "gone")
    assert not stale.native_possible and stale.reason == "gone"
    assert probe_display(env={}, platform="darwin", executable="/x/rerun").native_possible
    no_exe = probe_display(env={"DISPLAY": ":0"}, platform="linux", executable=None, reachable=lambda env: "")
    assert not no_exe.native_possible and "executable" in no_exe.reason


def _log_noise(rec, n=300, seed=0):
    """Incompressible points, so a file that received them is measurably larger than one that did not."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        rec.set_time("k", sequence=k)
        rec.log("world/noise", rr.Points3D(rng.random((10, 3))))


def test_headless_auto_serves_the_web_viewer_and_still_writes_the_file(tmp_path):
    empty, full = tmp_path / "empty.rrd", tmp_path / "full.rrd"
    rec0 = rr.RecordingStream("test_empty")
    assert open_live_view(rec0, "none", empty).mode == "none"
    close_live_view(rec0)

    rec = rr.RecordingStream("test_web")
    view = open_live_view(rec, "auto", full, probe=HEADLESS, web_port=0, grpc_port=0)
    assert view.mode == "web" and view.notes == ("no native viewer: no display (test)",)
    web, grpc = view.ports
    assert view.url.startswith(f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Frelay")
    with urllib.request.urlopen(view.url, timeout=10) as page:
        assert page.status == 200 and b"rerun" in page.read().lower()
    assert port_open("127.0.0.1", grpc)  # the stream the page connects to
    text = view.describe()
    assert view.url in text and f"ssh -L {web}:127.0.0.1:{web} -L {grpc}:127.0.0.1:{grpc}" in text
    _log_noise(rec)
    close_live_view(rec)
    # the file got the data too, not only the relay (30 kB of random points against a header)
    assert full.stat().st_size > empty.stat().st_size + 20_000


def test_a_native_viewer_that_cannot_start_falls_back_and_says_why(tmp_path):
    broken = DisplayProbe(display=True, executable=os.fspath(tmp_path / "missing" / "rerun"))
    rec = rr.RecordingStream("test_fallback_auto")
    auto = open_live_view(rec, "auto", tmp_path / "a.rrd", probe=broken, web_port=0, grpc_port=0)
    assert auto.mode == "web" and len(auto.notes) == 1 and "native viewer did not start" in auto.notes[0]
    close_live_view(rec)

    rec = rr.RecordingStream("test_fallback_native")
    native = open_live_view(rec, "native", tmp_path / "n.rrd", probe=broken, grpc_port=0)
    assert native.mode == "none" and "native viewer did not start" in native.notes[0]  # no silent switch to web
    assert f"rerun {tmp_path / 'n.rrd'}" in native.describe()
    _log_noise(rec)
    close_live_view(rec)
    assert (tmp_path / "n.rrd").stat().st_size > 20_000

    rec = rr.RecordingStream("test_no_display_native")
    headless = open_live_view(rec, "native", tmp_path / "h.rrd", probe=HEADLESS)
    assert headless.mode == "none" and headless.notes == ("no native viewer: no display (test)",)
    close_live_view(rec)


def test_taken_ports_are_replaced_and_bad_requests_raise(tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        assert free_port("127.0.0.1", taken) != taken
        rec = rr.RecordingStream("test_ports")
        view = open_live_view(rec, "web", tmp_path / "p.rrd", web_port=taken, grpc_port=0)
        assert view.mode == "web" and view.ports[0] != taken
        assert any(f"port {taken} was taken" in note for note in view.notes)
        close_live_view(rec)
    with pytest.raises(ValueError, match="viewer mode must be one of"):
        open_live_view(rr.RecordingStream("test_bad"), "window", tmp_path / "b.rrd")
    with pytest.raises(ValueError, match="no rrd_path"):
        open_live_view(rr.RecordingStream("test_nowhere"), "none", None)


# ---------------------------------------------------------------- the terminal


def test_key_map_names_every_key_and_the_wrench_it_commands():
    rfd, wfd = os.pipe()
    with os.fdopen(rfd, "r") as stream:
        dev = KeyboardDevice(stream, step=0.25)
        text = controls_help(dev, TeachDeviceModel.from_bounds(34.0, 3.4, deadband=0.05))
        dev.close()
    os.close(wfd)
    for key in KEYMAP:
        assert re.search(rf"\b{key} [+-]", text), key
    per_press = (0.25 - 0.05) / 0.95  # through the deadband
    assert f"{34 * per_press:.3g} N per press, bound 34 N" in text
    assert f"{3.4 * per_press:.3g} N m per press, bound 3.4 N m" in text
    assert "b: abort" in text and "q or Esc: quit" in text and "space: rest" in text


def test_spacemouse_help_names_its_buttons(monkeypatch):
    import types

    monkeypatch.setitem(sys.modules, "pyspacemouse", types.SimpleNamespace(open=lambda: True))
    text = controls_help(SpaceMouseDevice(button_events=("quit", "abort")), TeachDeviceModel.from_bounds(20.0, 2.0))
    assert "button 0: quit" in text and "button 1: abort" in text and "20 N, 2 N m" in text


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_terminal_status_updates_one_line_at_a_bounded_rate():
    out, clock = io.StringIO(), Clock()
    status = TerminalStatus(3, out, live=True, interval=0.1, width=200, clock=clock)
    status.start_demo(0, np.array([0.03, 0.04, 0, 1, 0, 0, 0]))
    assert "demo 0: waiting" in out.getvalue() and "50.0 mm from the goal" in out.getvalue()
    f_h = np.array([-17.0, 0.0, 8.5, 0.0, 0.0, 1.02])
    for k in range(10):  # 10 frames within 0.05 s of wall-clock time: one update
        clock.now += 0.005
        status.log_frame(0.02 * k, np.zeros(7), f_h, 0.0123)
    assert out.getvalue().count("goal") == 1
    clock.now += 0.2
    status.log_frame(0.5, np.zeros(7), f_h, 0.0111)
    live = out.getvalue().split("\r\x1b[K")[-1]
    assert live == status_line(0, 0.5, 0.0111, f_h, 0, 3, 0)
    assert "0.50 s" in live and "goal   11.1 mm" in live and "f -17.0  +0.0  +8.5 N" in live and "+1.02 N m" in live
    status.end_demo(DemoOutcome("aborted", None, 26))
    status.start_demo(1, np.zeros(7))
    clock.now += 1
    status.log_frame(0.3, np.zeros(7), f_h, 0.001)
    status.end_demo(DemoOutcome("success", None, 31))
    status.start_demo(2, np.zeros(7))
    status.end_demo(DemoOutcome("quit", None, 0))
    lines = [seg.split("\r\x1b[K")[-1] for seg in out.getvalue().split("\n")[:-1]]
    assert lines == [
        "demo 0: aborted after 26 frames (0.50 s), discarded   kept 0/3 tried 1",
        "demo 1: success after 31 frames (0.30 s), kept   kept 1/3 tried 2",
        "demo 2: quit after 0 frames (0.00 s), session ends   kept 1/3 tried 2",
    ]
    assert (status.kept, status.tried) == (1, 2)


def test_terminal_status_fits_the_width_and_a_log_file_gets_only_attempt_lines():
    out = io.StringIO()
    narrow = TerminalStatus(1, out, live=True, width=50, clock=Clock())
    narrow.log_frame(1.0, np.zeros(7), np.ones(6), 0.01)
    assert len(out.getvalue().split("\r\x1b[K")[-1]) == 49  # never wraps, so "\r" rewrites the whole line
    log = io.StringIO()
    quiet = TerminalStatus(1, log, clock=Clock())  # a StringIO is no terminal
    assert not quiet.live
    quiet.start_demo(0, np.zeros(7))
    quiet.log_frame(1.0, np.zeros(7), np.ones(6), 0.01)
    quiet.end_demo(DemoOutcome("timeout", None, 100))
    assert log.getvalue() == "demo 0: timeout after 100 frames (1.00 s), discarded   kept 0/1 tried 1\n"


# ---------------------------------------------------------------- the real script in a pseudo-terminal


class Terminal:
    """The master side of a pseudo-terminal: what the program wrote, and keys to type."""

    def __init__(self, fd: int):
        self.fd, self.seen, self._pos = fd, b"", 0

    def expect(self, pattern: str, timeout: float = 60.0) -> re.Match:
        """Wait for ``pattern`` in the output after the previous match."""
        end = time.monotonic() + timeout
        regex = re.compile(pattern.encode())
        while True:
            match = regex.search(self.seen, self._pos)
            if match:
                self._pos = match.end()
                return match
            if time.monotonic() > end or self._read(min(0.2, end - time.monotonic())) is None:
                tail = self.seen[-3000:].decode(errors="replace")
                raise AssertionError(f"no {pattern!r} in the terminal within {timeout} s; it shows:\n{tail}")

    def type(self, keys: str) -> None:
        os.write(self.fd, keys.encode())

    def drain(self, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end and self._read(0.2) is not None:
            pass

    def _read(self, timeout: float) -> bool | None:
        """True: read something; False: nothing yet; None: the program closed the terminal."""
        if not select.select([self.fd], [], [], max(timeout, 0.0))[0]:
            return False
        try:
            chunk = os.read(self.fd, 65536)
        except OSError:  # EIO: every writer has closed the slave side
            return None
        if not chunk:
            return None
        self.seen += chunk
        return True


@pytest.mark.long  # 18-23 s here (2 shared cores): ~13 s of imports and task build, ~3 s of interpreter exit
def test_teleoperate_script_in_a_headless_pseudo_terminal(tmp_path):
    """Keys in, the key map and status lines out, quit; results.json and the dataset agree with the keys.

    The toy brick starts 1.6 mm from its goal (no random spread), so keys decide each attempt:
    ``r`` (lift, 7 N) runs into the 0.5 s limit; ``r`` then ``b`` aborts; ``aaf`` (16 N back, 7 N down)
    seats it within a few frames. No display and no ``rerun`` on PATH: auto must serve the web viewer.
    """
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 200, 0, 0))
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PATH"] = "/usr/bin:/bin"  # the environment's bin (with the rerun executable) is not on PATH
    run_dir, dataset = tmp_path / "run", tmp_path / "demos.hdf5"
    start = "{nominal:[0.0015,0.0,0.0005],position_range:[0.0,0.0,0.0],tilt_max:0.0,tilt_min:0.0,yaw_max:0.0}"
    cmd = [
        sys.executable, os.fspath(ROOT / "scripts" / "teleoperate.py"), "input=keyboard", "n_demos=2",
        f"hydra.run.dir={run_dir}", f"dataset={dataset}", "session.max_duration_s=0.5",
        f"+task_kwargs.start={start}",
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdin=slave, stdout=slave, stderr=slave, env=env, cwd=tmp_path, start_new_session=True)
    os.close(slave)
    term = Terminal(master)
    try:
        term.expect(r"keyboard teach device", timeout=120)  # imports and the task's build come first
        term.expect(r"q or Esc: quit")
        url = term.expect(r"live view: open (http://127\.0\.0\.1:\d+/\S+) in a browser").group(1).decode()
        term.expect(r"no native viewer: no display")
        with urllib.request.urlopen(url, timeout=10) as page:  # served while the session runs
            assert page.status == 200
        term.expect(r"demo 0: waiting")
        term.type("r")
        term.expect(r"demo 0: timeout after 50 frames")
        term.expect(r"demo 1: waiting")  # the keyboard rested: the latched lift does not start demo 1
        term.type("r")
        term.expect(r"demo 1 +[0-9.]+ s \| goal +[0-9.]+ mm \| f +\+0\.0 +\+0\.0 +\+7\.2 N \| tau [^|]+ \| kept 0/2 tried 1")
        term.type("b")
        term.expect(r"demo 1: aborted after \d+ frames .* kept 0/2 tried 2")
        term.expect(r"demo 2: waiting")
        term.type("aaf")
        term.expect(r"demo 2: success after \d+ frames .*, kept   kept 1/2 tried 3")
        term.expect(r"demo 3: waiting")
        term.type("q")
        summary = term.expect(r'\{"dataset": .*\}')
        term.drain(30)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    assert json.loads(summary.group(0)) == {"dataset": os.fspath(dataset), "kept": 1, "tried": 3}
    results = json.loads((run_dir / "results.json").read_text())
    assert [a["reason"] for a in results["attempts"]] == ["timeout", "aborted", "success", "quit"]
    assert results["attempts"][0]["frames"] == 50 and results["attempts"][3]["frames"] == 0
    assert (results["kept"], results["tried"]) == (1, 3)
    assert results["viewer"]["mode"] == "web" and results["viewer"]["url"] == url
    ds = load_demos(dataset)
    assert ds.keys == ["demo_0"] and ds.demos[0].meta["session_trial"] == 2
    assert ds.demos[0].num_samples == results["attempts"][2]["frames"] + 1
    torch.testing.assert_close(
        torch.as_tensor(ds.demos[0].f_h[0]), torch.tensor([-16.1052, 0.0, -7.1579, 0.0, 0.0, 0.0]), atol=1e-3, rtol=0
    )  # the typed keys, through the deadband, are what was recorded
    assert (run_dir / "teleop.rrd").stat().st_size > 20_000
