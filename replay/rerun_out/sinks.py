"""Where a recording stream goes: a file, a spawned viewer, a running viewer, or the web viewer.
One registry, one function each; every one gets the default blueprint."""
from __future__ import annotations

import shutil
import sys
import uuid
from pathlib import Path

import rerun as rr

APPLICATION_ID = "rigreplay"


def new_stream(source: str) -> rr.RecordingStream:
    """A stream whose recording id is stable for the same log (re-exports replace, not duplicate)."""
    rid = uuid.uuid5(uuid.NAMESPACE_URL, f"rigreplay:{Path(source).resolve()}")
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=rid, send_properties=True)
    rr.send_recording_name(Path(source).name, recording=stream)
    return stream


def viewer_executable() -> str | None:
    """The `rerun` viewer of the SDK in use: beside this Python (a venv's bin/, which need not be
    on PATH when rigreplay is run by its full path), else whatever PATH has."""
    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.exists() else shutil.which("rerun")


def to_spawned_viewer(stream, blueprint, **_) -> None:
    rr.spawn(recording=stream, default_blueprint=blueprint, executable_path=viewer_executable())


def reachable(url: str | None, *, timeout_s: float = 3.0) -> bool:
    """Whether something listens at a viewer's gRPC address (the SDK's client would otherwise
    buffer, and block once its buffer is full, for a viewer that never comes)."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit((url or "rerun+http://127.0.0.1:9876/proxy").replace("rerun+", "", 1).replace("rerun://", "http://"))
    try:
        with socket.create_connection((parts.hostname or "127.0.0.1", parts.port or 9876), timeout=timeout_s):
            return True
    except OSError:
        return False


def to_running_viewer(stream, blueprint, *, url: str | None = None, **_) -> None:
    if not reachable(url):
        raise ConnectionError(f"nothing listens at {url or 'rerun+http://127.0.0.1:9876/proxy'}")
    stream.connect_grpc(url, default_blueprint=blueprint)


def to_web_viewer(stream, blueprint, *, open_browser: bool = True, web_port: int | None = None,
                  grpc_port: int | None = None, bind: str = "127.0.0.1", announce=None, **_):
    """The web viewer and its data server, run by the SDK's own ``rerun`` program so that they
    listen on ``bind`` only (127.0.0.1 unless asked: the SDK's in-process server listens on every
    interface); the recording streams to it. ``announce(page, url)`` is called as soon as the
    server is up. Returns (page URL, data URL, the server process)."""
    import subprocess
    import time
    from urllib.parse import quote

    grpc_port, web_port = grpc_port or 9876, web_port or 9090
    exe = viewer_executable()
    if exe is None:
        raise FileNotFoundError(2, "the rerun program of the SDK was not found", "rerun")
    # its own process group: the `rerun` launcher starts the viewer binary as a child, and both
    # must go when the server is stopped (stop_server)
    server = subprocess.Popen([exe, "--serve-web", "--bind", bind, "--port", str(grpc_port),
                               "--web-viewer-port", str(web_port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    host = "127.0.0.1" if bind in ("0.0.0.0", "::") else bind
    url = f"rerun+http://{host}:{grpc_port}/proxy"
    page = f"http://{host}:{web_port}/?url={quote(url, safe='')}"
    try:
        if announce is not None:
            announce(page, url)
        time.sleep(0.5)
        if server.poll() is not None:
            raise OSError(f"the web viewer could not start on {bind} (ports {grpc_port}, {web_port} in use?)")
        stream.connect_grpc(url, default_blueprint=blueprint)
        if open_browser:
            import webbrowser

            webbrowser.open(page)
    except BaseException:  # Ctrl-C while starting, or no server: never leave it running
        stop_server(server)
        raise
    return page, url, server


def stop_server(server) -> None:
    """Stop a server started by ``to_web_viewer``: its whole process group."""
    import os
    import signal
    import subprocess

    try:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
    except ProcessLookupError:
        return
    except subprocess.TimeoutExpired:
        os.killpg(server.pid, signal.SIGKILL)
        server.wait(timeout=10)


# (files: rrd_file.py, which also makes the write atomic)
VIEWER_SINKS = {"spawn": to_spawned_viewer, "connect": to_running_viewer, "serve-web": to_web_viewer}
