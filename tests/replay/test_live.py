"""rigreplay live / play (#26): a log played onto a bus with live listening gives, once the event is
over, what ``analyze`` of the recorded file gives; the recording holds the frames sent (as
python-can reads them back); a bus that goes away mid-event keeps the recording and says where.
In one process on python-can's ``virtual`` bus, and across processes on ``udp_multicast``."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import uuid

import can
import numpy as np
import pytest

from rigreplay.decoders.can_signals import load_dbc
from rigreplay.decoders.channels import load_map
from rigreplay.replay.live.play import log_messages, play
from rigreplay.replay.live.recorder import Recorder
from rigreplay.replay.live.run import run_bus
from rigreplay.replay.live.session import LiveOptions, LiveSession
from rigreplay.replay.live.window import Window
from rigreplay.replay.logs import LogOptions, analyze_log

from ..conftest import ROOT, SAMPLES

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)

RIGREPLAY = [sys.executable, "-m", "rigreplay.replay.cli"]
FILES = LogOptions(dbc=SAMPLES / "rig.dbc", rig=SAMPLES / "rig.toml")


def _frames(path):
    """(timestamp, id, extended, data) of every frame python-can reads from ``path``."""
    with can.LogReader(str(path)) as r:
        return [(m.timestamp, m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in r]


QUICK = LiveOptions(workers=0, estimate_every_s=1.0, model_every_s=1e9)  # the final result is what these test


def _live_virtual(log, tire, rig, tmp_path, *, pace: float, cut_after: int | None = None, opt=QUICK,
                  on_tick=lambda t: None, hold=None):
    """``log`` played onto a virtual bus (the log's timestamps kept) with a live session listening
    and recording to tmp_path/rec.blf; ``cut_after``: the listening bus is shut down after that many
    frames (the bus goes away); ``hold(message)``, called by the player after each frame it sends,
    may keep it waiting (the session then ends once the player is done, not on an idle bus).
    Returns (session, RunEnd, frames sent)."""
    # a name that does not end in digits: python-can's BLF writer takes trailing digits as the channel
    # number, a ushort (a uuid's last group often ends in more digits than that holds)
    channel = f"live-{uuid.uuid4().hex}-bus"
    rx = can.Bus(interface="virtual", channel=channel)
    tx = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    sent = []

    def on_sent(m):
        sent.append((m.timestamp, m.arbitration_id, m.is_extended_id, bytes(m.data)))
        if hold is not None:
            hold(m)
        if cut_after is not None and len(sent) == cut_after:
            # what was sent arrives (the session has taken every frame off the bus: on a loaded machine
            # a tick can take longer than any fixed wait), then the bus goes
            deadline = time.monotonic() + 30
            while not rx.queue.empty() and time.monotonic() < deadline:
                time.sleep(0.01)
            rx.shutdown()

    player = threading.Thread(target=play, args=(log_messages(log), tx),
                              kwargs={"pace": pace, "sent": on_sent, "stop": lambda: cut_after is not None
                                      and len(sent) >= cut_after})
    window = Window(load_dbc(SAMPLES / "rig.dbc"), load_map(None), source=str(tmp_path / "rec.blf"))
    session = LiveSession(window, tire, rig, opt)
    recorder = Recorder(tmp_path / "rec.blf")
    player.start()
    try:
        if hold is None:
            end = run_bus(rx, session, on_tick=on_tick, recorder=recorder, idle_stop_s=0.6)
        else:  # every frame is on the bus once the player is done: the last ones are read as the loop ends
            end = run_bus(rx, session, on_tick=on_tick, recorder=recorder, stop=lambda: not player.is_alive())
    finally:
        player.join()
        tx.shutdown()
        rx.shutdown()
    return session, end, sent


def _same_result(live, offline):
    assert [e.event for e in live.events] == [e.event for e in offline.events]
    for a, b in zip(live.events, offline.events, strict=True):
        assert a.v_star_measured_status == b.v_star_measured_status
        for x, y in ((a.v_star_measured_mps, b.v_star_measured_mps), (a.v_star_measured_bound_mps,
                                                                       b.v_star_measured_bound_mps)):
            assert (x is None) == (y is None)
            if x is not None:
                assert abs(x - y) < 0.01
        assert abs(a.t_lock_s - b.t_lock_s) < 1e-3


@pytest.mark.parametrize("name,tire", [("tire2_two_events.blf", "tire2"), ("tire1_v10.asc", "tire1")])
def test_live_on_a_virtual_bus_equals_analyze_of_the_recording(name, tire, rig, tmp_path, request):
    tire_params = request.getfixturevalue(tire)
    session, end, sent = _live_virtual(SAMPLES / name, tire_params, rig, tmp_path, pace=10.0)
    assert end.reason == "idle" and end.frames == len(sent), (end.reason, repr(end.error), end.frames, len(sent))
    recorded = _frames(tmp_path / "rec.blf")
    assert not list(tmp_path.glob(".*part*"))
    assert [r[1:] for r in recorded] == [s[1:] for s in sent]  # the frames, in order, bit for bit
    assert np.allclose([r[0] for r in recorded], [s[0] for s in sent], atol=1e-5, rtol=0)
    live = session.result()
    offline = analyze_log(tmp_path / "rec.blf", LogOptions(dbc=SAMPLES / "rig.dbc", tire=SAMPLES / f"tires/{tire}.toml",
                                                            rig=SAMPLES / "rig.toml")).summary()
    assert len(live.events) == (2 if "two" in name else 1)
    _same_result(live, offline)


def test_the_viewer_gets_one_live_layout_and_the_event_tabs_at_the_end(tire2, rig, tmp_path, monkeypatch):
    """rerun-sdk keeps every blueprint it builds: a session sends two (the fixed live tab at the start,
    a tab per event at the end), the open event's views under /live, and each event's own entities."""
    import rerun as rr

    from rigreplay.replay.rerun_out.live_bus import LiveSender
    from rigreplay.replay.rerun_out.rrd_file import rrd_file
    from rigreplay.replay.rerun_out.sinks import new_stream

    from .rrd_read import Rrd

    offline = analyze_log(SAMPLES / "tire2_two_events.blf")  # where event 0's hub comes to rest
    start_epoch_s, t_rest_0_s = offline.recording.start_epoch_s, offline.events[0].event.t_rest_s
    sent_blueprints = []
    real = rr.send_blueprint
    monkeypatch.setattr(rr, "send_blueprint", lambda bp, **kw: (sent_blueprints.append(bp), real(bp, **kw)))
    opt = LiveOptions(workers=0, estimate_every_s=1.0, model_every_s=1e9)  # (estimates: the test's cost)
    with rrd_file(tmp_path / "live.rrd", new_stream("test")) as stream:
        box = {}

        estimated = threading.Event()  # the session has had an estimate of event 0 back

        def on_tick(t):
            if "sender" not in box:
                box["sender"] = LiveSender(stream, tire2, rig, analysis=box["session"].analysis)
            box["sender"].tick(t)
            if any(c.index == 0 for c in t.causal):
                estimated.set()

        def hold(m):
            # the player waits 0.3 s of log after event 0's hub came to rest until the session has
            # estimated it once: at 10x pace on a loaded machine, one late tick could take the whole
            # event (rest to drum stop: 0.2 s of wall clock) before any estimate was due
            if m.timestamp - start_epoch_s > t_rest_0_s + 0.3 and not estimated.is_set():
                estimated.wait(60)

        import rigreplay.replay.live.session as session_mod

        real_init = session_mod.LiveSession.__init__
        monkeypatch.setattr(session_mod.LiveSession, "__init__",
                            lambda self, *a, **kw: (real_init(self, *a, **kw), box.setdefault("session", self))[0])
        _live_virtual(SAMPLES / "tire2_two_events.blf", tire2, rig, tmp_path, pace=10.0, opt=opt, on_tick=on_tick,
                      hold=hold)
        box["sender"].close()
    assert len(sent_blueprints) == 2
    tabs = [[c.name for c in bp.root_container.contents[0].contents] for bp in sent_blueprints]
    assert tabs[0] == ["live", "summary"] and len(tabs[1]) == 3 and tabs[1][2] == "summary"
    assert [str(n).split(" · ")[0] for n in tabs[1][:2]] == ["event 0", "event 1"]  # each named with its answer
    assert all(" · v* 4." in str(n) for n in tabs[1][:2]), tabs[1]
    rrd = Rrd(tmp_path / "live.rrd")
    try:
        got = rrd.entities()
    finally:
        rrd.close()
    for i in (0, 1):
        assert {f"/event_{i}/sigma_per_s/measured", f"/event_{i}/ring_speed_radps/measured"} <= got
    assert "/event_0/sigma_per_s/live" in got  # its last estimate (event 1 is over before one is due)
    assert {"/live/sigma_per_s/live", "/live/sigma_per_s/measured", "/signals/ring_speed_radps"} <= got


@pytest.mark.parametrize("receive", ["direct", "notifier"])
def test_a_bus_that_goes_away_mid_event_keeps_the_recording(receive, tire2, rig, tmp_path):
    # tire2_v10: lock at 3.46 s, drum stop at 5.62 s; frame 9000 is at about 4.7 s
    import dataclasses

    session, end, sent = _live_virtual(SAMPLES / "tire2_v10.blf", tire2, rig, tmp_path, pace=10.0, cut_after=9000,
                                       opt=dataclasses.replace(QUICK, receive=receive))
    assert end.reason == "bus error" and isinstance(end.error, can.CanError)
    assert end.open_index == 0 and end.open_event.t_stop_s is None  # it ended mid-event
    recorded = _frames(tmp_path / "rec.blf")
    assert [r[1:] for r in recorded] == [s[1:] for s in sent[:len(recorded)]] and len(recorded) == end.frames
    assert len(recorded) >= 8990
    t_first = sent[0][0]
    assert abs(end.t_last_epoch_s - recorded[-1][0]) < 1e-5 and 4.0 < recorded[-1][0] - t_first < 5.0
    live = session.result()
    offline = analyze_log(tmp_path / "rec.blf", LogOptions(dbc=SAMPLES / "rig.dbc", tire=SAMPLES / "tires/tire2.toml",
                                                            rig=SAMPLES / "rig.toml")).summary()
    assert live.events[0].t_stop_s is None
    _same_result(live, offline)


def test_events_sigma_and_v_star_arrive_as_the_data_do(tire2, rig, tire2_analysis):
    """The session fed the log's frames 50 ms at a time on a clock that runs with the log: the lock
    is reported within a tick or two of its confirmation, the causal sigma and v* come while the
    drum still turns (v* before the stop, near the final one), the model alongside from the rest,
    and the final result is the offline analysis of the log itself."""
    msgs = list(log_messages(SAMPLES / "tire2_v10.blf"))
    t0 = msgs[0].timestamp
    now = [0.0]
    window = Window(load_dbc(SAMPLES / "rig.dbc"), load_map(None), source="virtual:test")
    session = LiveSession(window, tire2, rig, LiveOptions(workers=0, estimate_every_s=0.1, model_every_s=1.0),
                          clock=lambda: now[0])
    ticks, i = [], 0
    while i < len(msgs):
        now[0] += 0.05
        j = i
        while j < len(msgs) and msgs[j].timestamp - t0 < now[0]:
            j += 1
        ticks.append((now[0], session.step(msgs[i:j])))
        i = j
    ticks.append((now[0], session.close()))
    final = tire2_analysis.events[0].event
    opened = [t for t, k in ticks if k.opened]
    assert len(opened) == 1 and final.t_lock_s < opened[0] < final.t_lock_s + 0.3  # confirm_s 0.1 after the lock
    causal = [(t, c) for t, k in ticks for c in k.causal]
    assert len(causal) > 5 and all(np.all(np.diff(c.growth.t_s) > 0) for _, c in causal if c.growth.t_s.size)
    first = next((t, c) for t, c in causal if c.v_star.v_star_mps is not None)
    assert first[0] < final.t_stop_s and abs(first[1].v_star.v_star_mps - 4.70) < 0.3
    assert any(k.models for _, k in ticks)
    done = [f for _, k in ticks for f in k.finished]
    assert len(done) == 1 and done[0].analysis.event.t_stop_s is not None
    _same_result(session.result(), tire2_analysis.summary())


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_the_recorder_takes_its_name_when_closed(suffix, tmp_path):
    out = tmp_path / f"rec{suffix}"
    rec = Recorder(out)
    msgs = [can.Message(timestamp=1.7e9 + i * 1e-3, arbitration_id=0x100 + i % 3, data=bytes([i % 256] * 8),
                        is_extended_id=False) for i in range(500)]
    for m in msgs:
        rec.writer.on_message_received(m)
    assert not out.exists() and rec.part.exists()  # never half-written under its final name
    rec.close()
    assert out.exists() and not rec.part.exists()
    assert [r[1:] for r in _frames(out)] == [(m.arbitration_id, False, bytes(m.data)) for m in msgs]


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_the_recorder_takes_a_channel_number_its_writer_cannot_hold(suffix, tmp_path):
    """A bus whose name ends in a large number (python-can's writers read it as the channel
    number; BLF packs 16 bits): the frames are recorded, on the writer's default channel."""
    rec = Recorder(tmp_path / f"rec{suffix}")
    msgs = [can.Message(timestamp=1.7e9 + i * 1e-3, arbitration_id=0x100, data=bytes([i] * 8), is_extended_id=False,
                        channel="rig-20261215") for i in range(50)]
    for m in msgs:
        rec.listener.on_message_received(m)
    out = rec.close()
    assert [r[1:] for r in _frames(out)] == [(m.arbitration_id, False, bytes(m.data)) for m in msgs]
    assert all(m.channel == "rig-20261215" for m in msgs)  # the session's own messages are left alone


def _cli(*args, timeout=60):
    return subprocess.run([*RIGREPLAY, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def test_cli_errors_are_one_line(tmp_path, capsys):
    """As the CLI says them (its ``main``, in this process: tests/test_faults.py runs the rest so)."""
    from rigreplay.replay.cli import main

    def cli(*argv):
        capsys.readouterr()
        rc = main(list(argv))
        return rc, capsys.readouterr().err

    base = ["--dbc", str(SAMPLES / "rig.dbc"), "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig",
            str(SAMPLES / "rig.toml"), "--no-viewer"]
    rc, err = cli("live", "--interface", "no_such_interface", "--channel", "x", *base)
    assert rc == 1 and err.strip().splitlines() == [
        'error: no_such_interface:x: cannot open the bus: Unknown interface type "no_such_interface"']
    rc, err = cli("live", "--interface", "virtual", "--channel", "x", "--record", str(tmp_path / "rec.txt"), *base)
    assert rc == 1 and err.startswith(f"error: {tmp_path / 'rec.txt'}: --record writes .asc, .blf, .csv, .log, .mf4, .trc")
    assert err.strip().endswith("not .txt")
    rc, err = cli("play", str(tmp_path / "none.blf"), "--interface", "virtual", "--channel", "x")
    assert rc == 1 and "none.blf" in err and len(err.strip().splitlines()) == 1


def _multicast_works(group: str, port: int) -> str | None:
    """None when loopback multicast carries a frame here; else why not."""
    try:
        with can.Bus(interface="udp_multicast", channel=group, port=port) as rx, \
                can.Bus(interface="udp_multicast", channel=group, port=port) as tx:
            tx.send(can.Message(arbitration_id=1, data=b"\x01"))
            return None if rx.recv(2.0) is not None else "no frame came back over loopback multicast"
    except Exception as exc:  # no multicast route, no msgpack ...
        return f"udp_multicast cannot be opened: {exc}"


def test_play_and_live_across_processes_on_udp_multicast(tmp_path, capsys):
    """Two processes: ``live`` listening (recording, .rrd), ``play`` sending; SIGTERM ends live."""
    group, port = "239.74.163.9", 43000 + os.getpid() % 2000
    why = _multicast_works(group, port)
    if why:
        pytest.skip(why)
    bus = ["--interface", "udp_multicast", "--channel", group, "--bus-option", f"port={port}"]
    live = subprocess.Popen([*RIGREPLAY, "live", *bus, "--dbc", str(SAMPLES / "rig.dbc"), "--tire",
                             str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
                             "--record", str(tmp_path / "rec.blf"), "--rrd", str(tmp_path / "live.rrd"), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert live.stdout.readline().startswith("listening on udp_multicast:")
        time.sleep(0.5)
        played = _cli("play", str(SAMPLES / "tire2_v10.blf"), *bus)
        assert played.returncode == 0, played.stderr
        time.sleep(1.0)
        live.send_signal(signal.SIGTERM)
        out, err = live.communicate(timeout=60)
    finally:
        if live.poll() is None:
            live.kill()
    assert live.returncode == 0, err
    import json

    result = json.loads(out[out.index("{"):])
    from .test_schema import validator

    validator("LogResult").validate(result)  # live --json prints what analyze --json does
    from rigreplay.replay.cli import main

    capsys.readouterr()  # `analyze` of the recording, as the CLI runs it (in this process)
    assert main(["analyze", str(tmp_path / "rec.blf"), "--dbc", str(SAMPLES / "rig.dbc"), "--tire",
                 str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"), "--json"]) == 0
    offline = json.loads(capsys.readouterr().out)
    assert [e["v_star_measured_status"] for e in result["events"]] == \
        [e["v_star_measured_status"] for e in offline["events"]] == ["measured"]
    # the frames are stamped on arrival: under the suite's load they come in bunches, and live (on the
    # data so far) and analyze (on the whole recording) rebuild their sample times each on its own
    # span (decoders/timebase.py): both within 0.05 m/s of the played log's own v* (issue #36's target)
    from rigreplay.replay.logs import analyze_log

    (played_event,) = analyze_log(SAMPLES / "tire2_v10.blf").summary().events
    for got in (result, offline):
        assert abs(got["events"][0]["v_star_measured_mps"] - played_event.v_star_measured_mps) < 0.05
    sent = [f[1:] for f in _frames(SAMPLES / "tire2_v10.blf")]
    got = [f[1:] for f in _frames(tmp_path / "rec.blf")]
    assert got == sent  # every frame, in order (loopback multicast loses none with the enlarged buffer)
    assert (tmp_path / "live.rrd").stat().st_size > 0 and not list(tmp_path.glob(".*part*"))


def test_a_recording_carries_a_manifest_so_analyze_needs_no_flags(tmp_path):
    """``live --record`` names the session's tire, rig and DBC beside the recording (issue 38.9)."""
    import can

    from rigreplay.replay.commands._live_run import _record_manifest
    from rigreplay.replay.live.recorder import Recorder

    class Args:
        tire, rig, dbc = SAMPLES / "tires/tire2.toml", SAMPLES / "rig.toml", SAMPLES / "rig.dbc"

    from rigreplay.models import load_rig, load_tire

    rec = Recorder(tmp_path / "rec.blf", manifest=_record_manifest(Args, load_tire(Args.tire), load_rig(Args.rig)))
    for m in can.BLFReader(str(SAMPLES / "tire2_v10.blf")):
        rec.listener.on_message_received(m)
    rec.close()
    assert (tmp_path / "rec.blf.manifest.json").is_file()
    (e,) = analyze_log(tmp_path / "rec.blf").summary().events  # no flags
    (ref,) = analyze_log(SAMPLES / "tire2_v10.blf").summary().events
    assert e.v_star_measured_mps == pytest.approx(ref.v_star_measured_mps, abs=1e-3)
