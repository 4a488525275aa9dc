"""Where a live Rerun view can go: a native viewer window, Rerun's web viewer served from here, or nowhere.

A session that streams to Rerun also writes every message to an ``.rrd`` file (a file sink teed with
the live sink), so a viewer that cannot open, or that dies mid-session, costs only the live picture:
the recording can be replayed later with ``rerun FILE``.

Modes (``VIEWER_MODES``):

- ``native``: spawn the Rerun viewer executable and stream to it. Needs a display (``DISPLAY`` or
  ``WAYLAND_DISPLAY`` on Linux; always assumed on macOS and Windows) and the executable, found on
  ``PATH`` or next to the running Python (a virtual environment whose ``bin`` is not on ``PATH``).
- ``web``: host a Rerun relay (gRPC) and the web viewer's page over HTTP in this process; the printed
  URL opens it in a browser (over SSH: forward both ports).
- ``none``: only the file.
- ``auto``: native where it can start, else web, else none; every fallback says why.

Written against rerun-sdk 0.47 (``RecordingStream.set_sinks``, ``FileSink``, ``GrpcSink``,
``RelayServerSink``, ``serve_web_viewer``); an SDK without them falls back to fewer modes and says so.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import quote

VIEWER_MODES = ("auto", "native", "web", "none")
NATIVE_SETTLE_CHECKS = 10  # times 0.1 s: how long a spawned viewer must keep listening to count as started


@dataclass(frozen=True)
class DisplayProbe:
    """What this machine can show.

    Attributes:
        display: a graphical session is reachable (or, on Linux, at least named by the environment).
        executable: path of the Rerun viewer executable, or ``None``.
        reason: why no native viewer can start (empty when it can).
    """

    display: bool
    executable: str | None
    reason: str = ""

    @property
    def native_possible(self) -> bool:
        """A native viewer can be tried: a display and the executable."""
        return self.display and self.executable is not None


def find_viewer_executable(
    which: Callable[[str], str | None] = shutil.which, python: str = sys.executable
) -> str | None:
    """The Rerun viewer executable: ``rerun`` on ``PATH``, else the one installed beside ``python``.

    rerun-sdk installs the viewer as a script in the environment's ``bin`` (``Scripts`` on Windows),
    which a shell that did not activate the environment does not have on ``PATH``; the SDK's own
    spawn searches only ``PATH`` and fails there ("Failed to find Rerun Viewer executable").
    """
    found = which("rerun")
    if found:
        return found
    for name in ("rerun", "rerun.exe"):
        candidate = Path(python).parent / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return os.fspath(candidate)
    return None


def display_reachable(env: Mapping[str, str] = os.environ) -> str:
    """Why no display server can be reached from ``env`` (Linux), or ``""`` when one accepts connections.

    Connects to the X server named by ``DISPLAY`` (its Unix socket for ``:N``, TCP port ``6000 + N``
    for ``host:N``, as over ``ssh -X``) or to the Wayland socket: a stale ``DISPLAY`` (an SSH session
    long closed) is caught here in milliseconds instead of by a viewer that starts and dies.
    """
    reasons = []
    wayland = env.get("WAYLAND_DISPLAY")
    if wayland:
        path = wayland if os.path.isabs(wayland) else os.path.join(env.get("XDG_RUNTIME_DIR", ""), wayland)
        if _unix_socket_open(path):
            return ""
        reasons.append(f"no Wayland compositor at {path}")
    display = env.get("DISPLAY")
    if display:
        host, _, rest = display.rpartition(":")
        number = rest.split(".")[0]
        if not number.isdigit():
            reasons.append(f"DISPLAY={display!r} is not of the form [host]:N")
        elif host in ("", "unix"):
            # X servers listen on the socket file and on Linux's abstract namespace; either will do
            path = f"/tmp/.X11-unix/X{number}"
            if _unix_socket_open(path) or _unix_socket_open("\0" + path):
                return ""
            reasons.append(f"no X server at DISPLAY={display!r} ({path})")
        elif port_open(host, 6000 + int(number)):
            return ""
        else:
            reasons.append(f"no X server at DISPLAY={display!r} (port {6000 + int(number)} on {host})")
    return "; ".join(reasons) or "no display (DISPLAY and WAYLAND_DISPLAY are unset)"


def probe_display(
    env: Mapping[str, str] = os.environ,
    platform: str = sys.platform,
    executable: str | None | bool = True,
    reachable: Callable[[Mapping[str, str]], str] = display_reachable,
) -> DisplayProbe:
    """Whether a native viewer can be tried here.

    Args:
        env: the environment (``DISPLAY``, ``WAYLAND_DISPLAY``, ``XDG_RUNTIME_DIR``).
        platform: ``sys.platform``; macOS and Windows sessions always have a display.
        executable: the viewer executable, ``None`` for none, or ``True`` to look it up
            (:func:`find_viewer_executable`).
        reachable: on Linux, ``env`` -> why no display server answers (``""``: one does).
    """
    exe = find_viewer_executable() if executable is True else executable or None
    reasons = []
    display = True
    if platform not in ("darwin", "win32"):
        why = reachable(env)
        display = not why
        if why:
            reasons.append(why)
    if exe is None:
        reasons.append(f"no Rerun viewer executable on PATH or beside {sys.executable}")
    return DisplayProbe(display=display, executable=exe, reason="; ".join(reasons))


@dataclass(frozen=True)
class LiveView:
    """The live view a session got.

    Attributes:
        mode: ``native``, ``web`` or ``none``: what is actually shown.
        url: the web viewer's page (``web``) or the stream the native viewer reads (``native``).
        rrd_path: the file every message also goes to, or ``None``.
        notes: why a requested or preferred mode was not used, in the order tried.
        ports: ``(web, grpc)`` ports in use for ``web``, for an SSH forwarding hint.
        bind_ip: the address the web mode serves on.
    """

    mode: str
    url: str | None = None
    rrd_path: str | None = None
    notes: tuple[str, ...] = ()
    ports: tuple[int, int] | None = None
    bind_ip: str = "127.0.0.1"

    def describe(self) -> str:
        """What to tell the operator: where the view is, why not elsewhere, where the recording goes."""
        if self.mode == "native":
            lines = [f"live view: Rerun viewer window ({self.url})"]
        elif self.mode == "web":
            lines = [f"live view: open {self.url} in a browser"]
            web, grpc = self.ports
            if self.bind_ip in ("127.0.0.1", "localhost"):
                lines.append(
                    f"  from another machine: ssh -L {web}:127.0.0.1:{web} -L {grpc}:127.0.0.1:{grpc} <this host>, "
                    "then the same URL"
                )
        else:
            lines = ["live view: none"]
            if self.rrd_path:
                lines.append(f"  replay the recording with: rerun {self.rrd_path}   (or run with viewer.mode=web)")
        lines += [f"  ({note})" for note in self.notes]
        if self.rrd_path:
            lines.append(f"recording: {self.rrd_path}")
        return "\n".join(lines)


def open_live_view(
    rec: Any,
    mode: str = "auto",
    rrd_path: str | os.PathLike | None = None,
    *,
    bind_ip: str = "127.0.0.1",
    web_port: int = 9090,
    grpc_port: int = 9876,
    probe: DisplayProbe | None = None,
) -> LiveView:
    """Attach the sinks of ``rec`` (a ``rerun.RecordingStream``): the file and the live view ``mode`` allows.

    Never raises for a viewer that cannot start: it falls back (``auto``: native, web, none; an explicit
    ``native`` or ``web``: none) and records why in the returned ``LiveView.notes``.

    Args:
        rec: the recording stream; call before logging anything (sinks get only later messages).
        mode: one of ``VIEWER_MODES``.
        rrd_path: also write every message there (``None``: no file; then ``mode`` must not end at none).
        bind_ip: the web mode's address; ``0.0.0.0`` also serves other machines and published container ports.
        web_port: the web viewer page's port; a taken port is replaced by a free one (``0``: any free port).
        grpc_port: the stream's port (the relay in web mode, the viewer in native mode; same rule for web).
        probe: what the machine can show (default :func:`probe_display`).

    Raises:
        ValueError: an unknown ``mode``, or nothing to write to (``rrd_path`` is ``None`` and no live view).
    """
    import rerun as rr

    if mode not in VIEWER_MODES:
        raise ValueError(f"viewer mode must be one of {VIEWER_MODES}, got {mode!r}")
    path = None if rrd_path is None else os.fspath(rrd_path)
    missing = [n for n in ("FileSink", "GrpcSink") if not hasattr(rr, n)] + (
        [] if hasattr(rr.RecordingStream, "set_sinks") else ["RecordingStream.set_sinks"]
    )
    if missing:
        raise RuntimeError(f"rerun-sdk {rr.__version__} lacks {missing}; this code needs rerun-sdk >= 0.47")
    files = [rr.FileSink(path)] if path is not None else []
    notes: list[str] = []
    order = {"auto": ("native", "web"), "native": ("native",), "web": ("web",), "none": ()}[mode]
    for kind in order:
        if kind == "native":
            probe = probe_display() if probe is None else probe
            if not probe.native_possible:
                notes.append(f"no native viewer: {probe.reason}")
                continue
            view = _try_native(rr, rec, files, probe.executable, grpc_port, notes)
        else:
            view = _try_web(rr, rec, files, bind_ip, web_port, grpc_port, notes)
        if view is not None:
            return LiveView(rrd_path=path, notes=tuple(notes), **view)
    if path is None:
        raise ValueError(f"no live view could open ({'; '.join(notes) or 'mode=none'}) and no rrd_path to write to")
    rec.set_sinks(*files)
    return LiveView(mode="none", rrd_path=path, notes=tuple(notes))


def close_live_view(rec: Any, timeout_s: float = 2.0) -> None:
    """Flush what is pending (at most ``timeout_s``) and close every sink of ``rec``; never raises.

    A live sink whose viewer is gone cannot be flushed; the file sink is still closed and complete.
    """
    # a vanished viewer makes both raise; neither may fail the session's end
    with contextlib.suppress(Exception):
        rec.flush(timeout_sec=timeout_s)
    with contextlib.suppress(Exception):
        rec.disconnect()


def free_port(bind_ip: str, preferred: int) -> int:
    """``preferred`` if it can be bound on ``bind_ip`` now, else a port the system picks (``0``: always)."""
    if preferred:
        with socket.socket() as s:
            try:
                s.bind((bind_ip, preferred))
                return preferred
            except OSError:
                pass
    with socket.socket() as s:
        s.bind((bind_ip, 0))
        return int(s.getsockname()[1])


def port_open(host: str, port: int, timeout_s: float = 0.5) -> bool:
    """Something accepts TCP connections on ``host:port``."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def _unix_socket_open(path: str) -> bool:
    if not hasattr(socket, "AF_UNIX"):
        return False
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(0.5)
        try:
            s.connect(path)
            return True
        except OSError:
            return False


def _try_native(rr: Any, rec: Any, files: list, executable: str, port: int, notes: list[str]) -> dict | None:
    try:
        port = port or free_port("127.0.0.1", 0)
        url = f"rerun+http://127.0.0.1:{port}/relay"
        # the SDK reuses a viewer already listening on the port; else it starts one and waits for it
        rr.spawn(port=port, connect=False, executable_path=executable, recording=rec)
    except Exception as err:  # noqa: BLE001 -- any failure to start a viewer means: try the next mode
        notes.append(f"native viewer did not start: {_first_line(err)}")
        return None
    # a viewer that cannot open its window (no GL, a display that refuses it) exits just after it
    # started listening, so the port must stay open for a moment, not only once
    for _ in range(NATIVE_SETTLE_CHECKS):
        if not port_open("127.0.0.1", port):
            notes.append(f"native viewer ({executable}) exited at start: can it open a window on this display?")
            return None
        time.sleep(0.1)
    rec.set_sinks(*files, rr.GrpcSink(url))
    return {"mode": "native", "url": url}


def _try_web(
    rr: Any, rec: Any, files: list, bind_ip: str, web_port: int, grpc_port: int, notes: list[str]
) -> dict | None:
    if not (hasattr(rr, "RelayServerSink") and hasattr(rr, "serve_web_viewer")):
        notes.append(f"no web viewer: rerun-sdk {rr.__version__} lacks RelayServerSink / serve_web_viewer (0.47 has them)")
        return None
    try:
        grpc = free_port(bind_ip, grpc_port)
        rec.set_sinks(*files, rr.RelayServerSink(bind_ip, grpc))
        web = free_port(bind_ip, web_port)
        host = socket.gethostname() if bind_ip == "0.0.0.0" else bind_ip
        relay = f"rerun+http://{host}:{grpc}/relay"
        rr.serve_web_viewer(bind_ip=bind_ip, web_port=web, open_browser=False, connect_to=relay)
    except Exception as err:  # noqa: BLE001 -- a port or server failure means: no web view
        notes.append(f"web viewer did not start: {_first_line(err)}")
        return None
    taken = [f"{p} was taken, using {q}" for p, q in ((grpc_port, grpc), (web_port, web)) if p and p != q]
    notes.extend(f"port {t}" for t in taken)
    return {
        "mode": "web",
        "url": f"http://{host}:{web}/?url={quote(relay, safe='')}",
        "ports": (web, grpc),
        "bind_ip": bind_ip,
    }


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__
