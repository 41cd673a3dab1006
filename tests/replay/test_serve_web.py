"""``rigreplay view --serve-web`` as a user runs it (a subprocess): stopped by SIGTERM or Ctrl-C it
ends its viewer server and exits 0, quietly, leaving no process and no port behind; a taken port
is one line naming the port, said before any URL."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ..conftest import SAMPLES
from .proc_read import read_until

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")

RIGREPLAY = str(Path(sys.executable).with_name("rigreplay"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _processes() -> dict[int, tuple[int, int, str]]:
    """pid -> (parent pid, process group, state) of every process, from /proc/<pid>/stat."""
    out = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) "
        out[int(stat.parent.name)] = (int(fields[1]), int(fields[2]), fields[0])
    return out


def _descendants(pid: int) -> set[int]:
    procs, found, todo = _processes(), set(), [pid]
    while todo:
        parent = todo.pop()
        for p, (ppid, _, _) in procs.items():
            if ppid == parent and p not in found:
                found.add(p)
                todo.append(p)
    return found


def _alive(pids: set[int], groups: set[int]) -> set[int]:
    """The processes among ``pids`` or in the process groups ``groups`` that still run (a zombie
    waiting for a reaper that never comes in a container is not running)."""
    return {p for p, (_, pgid, state) in _processes().items() if (p in pids or pgid in groups) and state != "Z"}


def _listened(port: int) -> bool:
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] == "0A" and int(cols[1].rsplit(":", 1)[1], 16) == port:
                return True
    return False


def _serve(web: int, grpc: int) -> subprocess.Popen:
    # SIGINT as a terminal's Ctrl-C delivers it (a shell's background job would inherit it ignored)
    return subprocess.Popen([RIGREPLAY, "view", str(SAMPLES / "tire2_v10.blf"), "--serve-web", "--no-browser",
                             "--web-port", str(web), "--grpc-port", str(grpc)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stop_signal_ends_the_server_and_frees_its_ports(sig):
    web, grpc = _free_port(), _free_port()
    proc = _serve(web, grpc)
    try:
        out = read_until(proc, "open http", timeout_s=60)
        assert f"open http://127.0.0.1:{web}/" in out, out
        assert _listened(web) and _listened(grpc)  # announced once it listens
        children = _descendants(proc.pid)
        assert children, "the server runs as a child process"
        groups = {_processes()[p][1] for p in children} - {os.getpgid(proc.pid)}
        started = time.monotonic()
        proc.send_signal(sig)
        rest, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert time.monotonic() - started < 8
    assert err == ""  # no gRPC ERROR lines from the SDK or the server
    deadline = time.monotonic() + 3
    while _alive(children, groups) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(children, groups)
    assert not _listened(web) and not _listened(grpc)


@pytest.mark.parametrize("taken", ["web", "grpc"])
def test_a_taken_port_is_one_line_naming_it_before_any_url(taken):
    web, grpc = _free_port(), _free_port()
    port, flag = (web, "--web-port") if taken == "web" else (grpc, "--grpc-port")
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", port))
        holder.listen()
        r = subprocess.run([RIGREPLAY, "view", str(SAMPLES / "tire2_v10.blf"), "--serve-web", "--no-browser",
                            "--web-port", str(web), "--grpc-port", str(grpc)],
                           capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert "open" not in r.stdout and "serving" not in r.stdout
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"error: port {port} is taken (by ") and lines[0].endswith(f"choose another with {flag}")
    assert f"pid {os.getpid()}" in lines[0]  # this test's process holds it
