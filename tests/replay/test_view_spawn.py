"""``rigreplay view`` with a spawned viewer never hangs: no display, a viewer that fails to
start, one that never listens and one that exits while the data are sent each end the command
in seconds with one line, and leave no child (live or defunct) behind. The viewers here are
small scripts standing in for rerun's binary (``RERUN_CLI_PATH``, which the sink honours as
rerun's own launcher does), and the real binary saving what it receives for the path that works."""
from __future__ import annotations

import os
import signal
import socket
import sys
import time

import psutil
import pytest
import rerun as rr

from rigreplay.replay.cli import main
from rigreplay.replay.rerun_out.sinks import NO_DISPLAY, ViewerUnavailable, to_spawned_viewer, viewer_binary

from ..conftest import SAMPLES
from .rrd_read import Rrd


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def stream():
    """A recording stream, disconnected after the test (a sink left pointing at a dead viewer would
    keep the SDK's client retrying in this worker, under the tests that come after)."""
    s = rr.RecordingStream("test")
    yield s
    s.disconnect()


def _fake_viewer(tmp_path, monkeypatch, body: str):
    script = tmp_path / "fake-rerun"
    script.write_text(f"#!{sys.executable}\nimport sys, time, socket\n{body}\n")
    script.chmod(0o755)
    monkeypatch.setenv("RERUN_CLI_PATH", str(script))
    monkeypatch.setenv("DISPLAY", ":99")  # a display is named; the viewer decides whether it works
    return script


def _children_running(name: str) -> list[psutil.Process]:
    out = []
    for child in psutil.Process().children(recursive=True):
        try:
            if any(name in part for part in child.cmdline()) or child.status() == psutil.STATUS_ZOMBIE:
                out.append(child)
        except psutil.NoSuchProcess:
            continue
    return out


def test_no_display_is_one_line_before_any_work(monkeypatch, capsys):
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(var, raising=False)
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is Linux's (X / Wayland)")
    t0 = time.monotonic()
    assert main(["view", str(SAMPLES / "tire2_v10.blf")]) == 1
    assert time.monotonic() - t0 < 10
    out, err = capsys.readouterr()
    assert err.strip() == f"error: {NO_DISPLAY}"
    assert out == ""  # said before the log was analyzed


def test_a_viewer_that_fails_to_start_is_said_and_reaped(tmp_path, monkeypatch, capsys, stream):
    script = _fake_viewer(tmp_path, monkeypatch, 'print("Error: no window server here", file=sys.stderr); sys.exit(1)')
    t0 = time.monotonic()
    with pytest.raises(ViewerUnavailable, match="exited as it started .*no window server here"):
        to_spawned_viewer(stream, None, port=_free_port())
    assert time.monotonic() - t0 < 10
    assert _children_running(script.name) == []


def test_a_viewer_that_never_listens_is_stopped(tmp_path, monkeypatch, stream):
    script = _fake_viewer(tmp_path, monkeypatch, "time.sleep(60)")
    t0 = time.monotonic()
    with pytest.raises(ViewerUnavailable, match="did not start within 1 s"):
        to_spawned_viewer(stream, None, port=_free_port(), start_timeout_s=1.0)
    assert time.monotonic() - t0 < 5
    assert _children_running(script.name) == []


def test_a_viewer_that_exits_while_data_are_sent(tmp_path, monkeypatch, stream):
    port = _free_port()
    script = _fake_viewer(tmp_path, monkeypatch, f"""
s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
s.bind(("127.0.0.1", {port})); s.listen()
time.sleep(0.5)
print("Error: the GPU went away", file=sys.stderr); sys.exit(3)""")
    viewer = to_spawned_viewer(stream, None, port=port)
    assert viewer is not None
    rr.log("/x", rr.Scalars(1.0), recording=stream)
    time.sleep(1.0)
    t0 = time.monotonic()
    with pytest.raises(ViewerUnavailable, match="exited while the data were sent .*GPU went away"):
        viewer.flush(stream)
    assert time.monotonic() - t0 < 10
    viewer.stop()
    assert _children_running(script.name) == []


def test_a_viewer_that_works_gets_the_data(tmp_path, monkeypatch, stream):
    real = viewer_binary()
    recv = tmp_path / "received.rrd"
    # the real viewer, saving what it receives instead of opening a window
    _fake_viewer(tmp_path, monkeypatch, f"import os; os.execv({real!r}, [{real!r}, *sys.argv[1:], '--save', {str(recv)!r}])")
    viewer = to_spawned_viewer(stream, None, port=_free_port(), start_timeout_s=20.0)
    try:
        for i in range(50):
            stream.set_time("log_time_s", duration=i * 0.01)
            rr.log("/ring_speed_radps", rr.Scalars(float(i)), recording=stream)
        viewer.flush(stream)
        stream.disconnect()  # (the viewer's --save closes once its client has gone)
        time.sleep(1.0)
    finally:
        os.killpg(viewer.proc.pid, signal.SIGINT)
        viewer.proc.wait(timeout=30)
        viewer.stop()  # (reaped already: closes its log)
    rrd = Rrd(recv)
    try:
        _, values = rrd.series("/ring_speed_radps")
        assert values.size == 50 and values[-1] == 49.0
    finally:
        rrd.close()
