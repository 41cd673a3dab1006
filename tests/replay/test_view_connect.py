"""``rigreplay view --connect`` streams to a running viewer: here a headless ``rerun`` that
saves what it receives (``rerun --port P --save FILE``), read back with rerun's API."""
from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rigreplay.replay.cli import main

from ..conftest import SAMPLES
from .proc_read import read_until
from .rrd_read import Rrd

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_view_connect_streams_to_a_running_viewer(tmp_path):
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    port = _free_port()
    recv = tmp_path / "received.rrd"
    # SIGINT as a terminal's Ctrl-C delivers it (a shell's background job would inherit it ignored)
    proc = subprocess.Popen([exe, "--port", str(port), "--save", str(recv)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                time.sleep(0.1)
        assert main(["view", str(SAMPLES / "tire2_v10.blf"), "--connect", f"rerun+http://127.0.0.1:{port}/proxy"]) == 0
        time.sleep(1.0)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    # (rerun's --save stream has no footer when stopped, so `rrd verify` does not apply to it)
    rrd = Rrd(recv)
    try:
        assert {"/signals/ring_speed_radps", "/event_0/sigma_per_s/measured", "/summary"} <= rrd.entities()
        _, ring = rrd.series("/signals/ring_speed_radps")
        assert ring.size > 6000
    finally:
        rrd.close()


def listening_addresses(port: int) -> set[str]:
    """The IPv4 addresses a TCP port is listened on, from /proc/net/tcp (state 0A = LISTEN)."""
    import socket
    import struct

    out = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        addr, p = local.split(":")
        if state == "0A" and int(p, 16) == port:
            out.add(socket.inet_ntoa(struct.pack("<I", int(addr, 16))))
    return out


def test_view_serve_web_serves_the_web_viewer(tmp_path):
    import urllib.request

    web, grpc = _free_port(), _free_port()
    exe = str(Path(sys.executable).with_name("rigreplay"))
    proc = subprocess.Popen([exe, "view", str(SAMPLES / "tire2_v10.blf"), "--serve-web", "--no-browser",
                             "--web-port", str(web), "--grpc-port", str(grpc)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        page = None
        while time.monotonic() < deadline and page is None:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=1).read()
            except OSError:
                time.sleep(0.3)
        assert page is not None and b"<html" in page.lower()
        assert listening_addresses(web) == {"127.0.0.1"}  # not every interface, unless --bind says so
        # the page can answer (the server is a child process) a moment before the command has
        # checked both ports and said so: the stop signal only once it has
        said = read_until(proc, "serving", timeout_s=30)
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert "serving" in said and proc.returncode == 0, said + out + err


def test_view_connect_to_nobody_is_a_clear_error(capsys):
    port = _free_port()
    assert main(["view", str(SAMPLES / "tire1_v10.log"), "--connect", f"rerun+http://127.0.0.1:{port}/proxy"]) == 1
    err = capsys.readouterr().err
    assert f"error: rerun+http://127.0.0.1:{port}/proxy: could not reach a Rerun viewer" in err
