"""Where a recording stream goes: a file, a spawned viewer, a running viewer, or the web viewer.
One registry, one function each; every one gets the default blueprint."""
from __future__ import annotations

import shutil
import sys
import uuid
from pathlib import Path

import rerun as rr

from ..errors import PortTakenError, ViewerUnavailable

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


def viewer_binary() -> str | None:
    """The viewer binary itself (rerun-sdk's ``rerun`` program is a Python launcher that runs it
    as a child): run directly, a served viewer is one process, ours to wait for. The launcher
    where the binary is not found (RERUN_CLI_PATH, which the launcher honours, first)."""
    import importlib.util
    import os

    if os.environ.get("RERUN_CLI_PATH"):
        return os.environ["RERUN_CLI_PATH"]
    spec = importlib.util.find_spec("rerun_cli")
    binary = Path(spec.origin).with_name("rerun") if spec is not None and spec.origin else None
    return str(binary) if binary is not None and binary.is_file() else viewer_executable()


NO_DISPLAY = "no display for the viewer: use export -o OUT.rrd or view --serve-web"


def display_available() -> bool:
    """Whether a window can open: on Linux an X or Wayland display must be named (elsewhere the
    system's own window server is assumed)."""
    import os

    if not sys.platform.startswith("linux"):
        return True
    return any(os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def check_can_spawn() -> None:
    """Before any work: ``ViewerUnavailable`` where a spawned viewer could not open a window."""
    if not display_available():
        raise ViewerUnavailable(NO_DISPLAY)


class SpawnedViewer:
    """A viewer this process started (in a session of its own, so it outlives the command, as a
    window the user is looking at should). ``check`` raises ``ViewerUnavailable`` once it has
    exited, with the first line it printed; ``flush`` sends what is buffered without ever waiting
    on a viewer that is gone."""

    def __init__(self, proc, log):
        self.proc, self.log = proc, log

    def said(self) -> str:
        """What the viewer printed: its first error line (or first line, at most 200 characters), else its
        exit status."""
        self.log.seek(0)
        lines = [ln.strip() for ln in self.log.read().decode("utf-8", "replace").splitlines() if ln.strip()]
        errors = [ln for ln in lines if "error" in ln.lower()] or lines
        return errors[0][:200] if errors else f"exit status {self.proc.returncode}"

    def check(self, *, when: str, stream=None) -> None:
        """``ViewerUnavailable`` if the viewer has exited (``when`` says at what point); ``stream`` is
        disconnected first."""
        if self.proc.poll() is not None:
            if stream is not None:
                stream.disconnect()  # (the SDK's client would go on retrying a viewer that is gone)
            raise ViewerUnavailable(f"the viewer exited {when} ({self.said()}): "
                                    "use export -o OUT.rrd or view --serve-web")

    def stop(self) -> None:
        """Kills the viewer's process group if it still runs, reaps it and closes its log."""
        import os
        import signal

        if self.proc.poll() is None:
            import contextlib

            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait()  # reaped: no defunct child left
        self.log.close()

    def flush(self, stream, *, limit_s: float = 120.0) -> None:
        """Flush in short steps, looking at the viewer between them (the SDK's flush would wait on a
        viewer that is gone for as long as it is told to)."""
        import time

        end = time.monotonic() + limit_s
        while True:
            try:
                stream.flush(timeout_sec=1.0)
                done = True
            except RuntimeError as exc:  # the SDK raises at its timeout, and when the connection is severed
                self.check(when="while the data were sent", stream=stream)
                if "time" not in str(exc).lower():
                    raise ViewerUnavailable(f"the connection to the viewer failed ({str(exc).splitlines()[0]}): "
                                            "use export -o OUT.rrd or view --serve-web") from None
                done = False
            self.check(when="while the data were sent", stream=stream)
            if done:
                return
            if time.monotonic() > end:
                raise ViewerUnavailable(f"the viewer took more than {limit_s:g} s to take the data: "
                                        "use export -o OUT.rrd or view --serve-web")


def to_spawned_viewer(stream, blueprint, *, port: int = 9876, start_timeout_s: float = 10.0, **_) -> SpawnedViewer | None:
    """Start the viewer (rerun-sdk's binary, run directly: its exit is ours to see), wait until it
    listens, then stream to it. A viewer already listening on the port is used as it is (as
    ``rr.spawn`` does; None returned). Raises ``ViewerUnavailable`` — never waits for ever — where
    there is no display, the viewer exits as it starts, or it does not listen within
    ``start_timeout_s``; a viewer that failed is killed and reaped."""
    import os
    import subprocess
    import tempfile
    import time

    check_can_spawn()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    if reachable(url, timeout_s=0.5):
        stream.connect_grpc(url, default_blueprint=blueprint)
        return None
    exe = viewer_binary()
    if exe is None:
        raise ViewerUnavailable("no Rerun viewer program found (rerun-sdk's `rerun`): "
                                "use export -o OUT.rrd or view --serve-web")
    log = tempfile.TemporaryFile()  # noqa: SIM115 -- lives as long as the viewer's handle
    proc = subprocess.Popen([exe, "--port", str(port), "--memory-limit", "75%", "--server-memory-limit", "1GiB",
                             "--expect-data-soon"], stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                            start_new_session=True, env={**os.environ, "RERUN_APP_ONLY": "true"})
    viewer = SpawnedViewer(proc, log)
    end = time.monotonic() + start_timeout_s
    try:
        while not reachable(url, timeout_s=0.2):
            viewer.check(when="as it started")
            if time.monotonic() > end:
                raise ViewerUnavailable(f"the viewer did not start within {start_timeout_s:g} s: "
                                        "use export -o OUT.rrd or view --serve-web")
            time.sleep(0.1)
    except BaseException:
        viewer.stop()
        raise
    stream.connect_grpc(url, default_blueprint=blueprint)
    return viewer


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
    """Streams to the viewer at ``url`` (default: the local one) with ``blueprint``; a
    ``ConnectionError`` when nothing listens there."""
    if not reachable(url):
        raise ConnectionError(f"nothing listens at {url or 'rerun+http://127.0.0.1:9876/proxy'}")
    stream.connect_grpc(url, default_blueprint=blueprint)


def port_free(bind: str, port: int) -> bool:
    """Whether a server could listen on ``bind:port`` now (SO_REUSEADDR, as the viewer's server
    sets it: connections of an earlier run left in TIME_WAIT do not count as taken)."""
    import socket

    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((bind, port))
        except OSError:
            return False
    return True


def port_owner(port: int) -> str | None:
    """``name, pid N`` of the process listening on a TCP port, from /proc (Linux; None elsewhere
    or when the owner is another user's)."""
    inodes = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if cols[3] == "0A" and int(cols[1].rsplit(":", 1)[1], 16) == port:  # 0A: LISTEN
                inodes.add(f"socket:[{cols[9]}]")
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            if any(str(fd.readlink()) in inodes for fd in (proc / "fd").iterdir()):
                return f"{(proc / 'comm').read_text().strip()}, pid {proc.name}"
        except OSError:
            continue
    return None


def warn_if_public(bind: str) -> None:
    """One line on stderr where the served viewer listens beyond this machine (every interface, or
    an address that is not a loopback one): anyone who reaches it sees the data."""
    import ipaddress

    try:
        local = ipaddress.ip_address(bind).is_loopback
    except ValueError:
        local = bind in ("localhost",)
    if not local:
        print(f"warning: --bind {bind}: the web viewer and its data are served to the network (every host that "
              "reaches this machine's port can read the log); --bind 127.0.0.1 keeps them to this machine",
              file=sys.stderr, flush=True)


def check_web_ports(*, bind: str = "127.0.0.1", web_port: int | None = None,
                    grpc_port: int | None = None) -> tuple[int, int]:
    """The web viewer's (web, gRPC) ports, defaults filled in (9090, 9876); ``PortTakenError``
    for the first that another program listens on."""
    web_port, grpc_port = web_port or 9090, grpc_port or 9876
    for port, flag in ((web_port, "--web-port"), (grpc_port, "--grpc-port")):
        if not port_free(bind, port):
            raise PortTakenError(port, port_owner(port), flag)
    return web_port, grpc_port


def _wait_listening(server, host: str, port: int, *, timeout_s: float = 20.0) -> bool:
    """Wait until the server accepts connections on ``port`` (False if it exited first)."""
    import socket
    import time

    deadline = time.monotonic() + timeout_s
    while server.poll() is None and time.monotonic() < deadline:
        try:
            socket.create_connection((host, port), timeout=0.5).close()
            return True
        except OSError:
            time.sleep(0.05)
    return False


def to_web_viewer(stream, blueprint, *, open_browser: bool = True, web_port: int | None = None,
                  grpc_port: int | None = None, bind: str = "127.0.0.1", announce=None, **_):
    """The web viewer and its data server, run by the SDK's own ``rerun`` program so that they
    listen on ``bind`` only (127.0.0.1 unless asked: the SDK's in-process server listens on every
    interface); the recording streams to it. Both ports are checked first (``PortTakenError``
    names the one taken); ``announce(page, url)`` is called once the server listens. Returns
    (page URL, data URL, the server process); stop it with ``stop_server``."""
    import os
    import subprocess
    from urllib.parse import quote

    web_port, grpc_port = check_web_ports(bind=bind, web_port=web_port, grpc_port=grpc_port)
    exe = viewer_binary()
    if exe is None:
        raise FileNotFoundError(2, "the rerun program of the SDK was not found", "rerun")
    # its own process group (stop_server ends the group: a launcher's child too); its log stays
    # off our stderr
    server = subprocess.Popen([exe, "--serve-web", "--bind", bind, "--port", str(grpc_port),
                               "--web-viewer-port", str(web_port)], env={**os.environ, "RUST_LOG": "off"},
                              stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    host = "127.0.0.1" if bind in ("0.0.0.0", "::") else bind
    url = f"rerun+http://{host}:{grpc_port}/proxy"
    page = f"http://{host}:{web_port}/?url={quote(url, safe='')}"
    try:
        if not (_wait_listening(server, host, grpc_port) and _wait_listening(server, host, web_port)):
            raise OSError(f"the web viewer could not start on {bind} (ports {grpc_port}, {web_port})")
        stream.connect_grpc(url, default_blueprint=blueprint)
        if announce is not None:
            announce(page, url)
        if open_browser:
            import webbrowser

            webbrowser.open(page)
    except BaseException:  # Ctrl-C or SIGTERM while starting, or no server: never leave it running
        stop_server(server, stream=stream)
        raise
    return page, url, server


def stop_server(server, *, stream=None, timeout_s: float = 5.0) -> None:
    """Stop a server started by ``to_web_viewer``: ``stream`` is disconnected from it first (so
    the SDK's client does not log the severed connection), then its process group gets SIGTERM,
    SIGKILL after ``timeout_s``, and whatever else is left in the group SIGKILL."""
    import contextlib
    import os
    import signal
    import subprocess

    if stream is not None:
        with contextlib.suppress(Exception):  # stopping anyway
            stream.disconnect()
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(server.pid, sig)
            server.wait(timeout=timeout_s)
            break
        except ProcessLookupError:
            break
        except subprocess.TimeoutExpired:
            continue
    with contextlib.suppress(ProcessLookupError, PermissionError):  # anything it started in its group
        os.killpg(server.pid, signal.SIGKILL)


# (files: rrd_file.py, which also makes the write atomic)
VIEWER_SINKS = {"spawn": to_spawned_viewer, "connect": to_running_viewer, "serve-web": to_web_viewer}
