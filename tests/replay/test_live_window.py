"""The live window's per-tick savings change nothing it gives: the role choice kept between ticks
(``live.roles``) maps as ``roles_of`` does every time, the Recording's series made lazily are the
frames ``open_recording`` would hold, the bus read in one burst a tick takes every frame, and the
recorder written a tick's batch at a time records every frame as one at a time does."""
from __future__ import annotations

import pickle
import time

import can
import numpy as np
import polars as pl
from polars.testing import assert_frame_equal

from rigreplay.decoders.can_signals import load_dbc
from rigreplay.decoders.channels import load_map
from rigreplay.replay.live import roles as live_roles
from rigreplay.replay.live.play import log_messages
from rigreplay.replay.live.recorder import Recorder
from rigreplay.replay.live.source import DirectInbox, raw_frames
from rigreplay.replay.live.window import LazySeries, Window

from ..conftest import SAMPLES


def _batches(seconds: float = 5.0, tick_s: float = 0.05):
    msgs = list(log_messages(SAMPLES / "tire2_v10.blf"))
    t0 = msgs[0].timestamp
    out: dict[int, list] = {}
    for m in msgs:
        if m.timestamp - t0 < seconds:
            out.setdefault(int((m.timestamp - t0) / tick_s), []).append(m)
    return [out[k] for k in sorted(out)]


def _window():
    return Window(load_dbc(SAMPLES / "rig.dbc"), load_map(None), source="virtual:test")


def test_the_kept_role_choice_maps_as_roles_of_on_every_tick(monkeypatch):
    kept, full = _window(), _window()
    monkeypatch.setattr(full.mapping, "_choice", lambda *a: None)  # never kept: roles_of every tick
    compared = 0
    for i, batch in enumerate(_batches()):
        for w in (kept, full):
            w.add(raw_frames(batch))
        if i % 10 == 9:
            a, b = kept.recording(), full.recording()
            assert (a is None) == (b is None)
            if a is not None:
                assert_frame_equal(a.frame, b.frame)
                assert a.sources == b.sources and a.channels == b.channels and a.inputs == b.inputs
                assert sorted(a.series) == sorted(b.series)
                for role in a.series:
                    assert_frame_equal(a.series[role], b.series[role])
                compared += 1
        sa, sb = kept.samples(last_s=0.3), full.samples(last_s=0.3)
        assert (sa is None) == (sb is None)
        if sa is not None:
            assert sa.series.keys() == sb.series.keys()
            for role, (t, v) in sa.series.items():
                np.testing.assert_array_equal(t, sb.series[role][0])
                np.testing.assert_array_equal(v, sb.series[role][1])
    assert compared >= 8
    assert any(k is not None for k in kept.mapping.kept.values())  # the choice was kept, not remade


def test_a_candidate_passed_over_for_want_of_values_is_not_kept():
    w = _window()
    for batch in _batches(1.0):
        w.add(raw_frames(batch))
    units, ranges = w._described()

    def sig():  # (roles_of scales the decoded columns in place: a fresh copy each time, as the window's)
        cols = {name: c.copy() for name, c in w.messages.items()}
        cols["Brake"]["BrakeTorque"][:] = np.nan  # offered, but no value: roles_of looks at the next candidate
        return live_roles._Signals(can=cols, can_units=units, can_ranges=ranges)

    mapping = live_roles.RoleMapping(w.mapping.path, w.cmap)
    key = tuple(w.messages)
    roles = mapping.roles(sig(), key)
    assert "brake_torque_nm" not in roles.series and mapping.kept == {key: None}
    again = mapping.roles(sig(), key)  # mapped in full again
    assert again.sources == roles.sources and again.series.keys() == roles.series.keys()


def test_lazy_series_are_the_frames_and_travel_as_arrays():
    t, v = np.arange(5.0), np.linspace(0.0, 1.0, 5)
    s = LazySeries({"ring_speed_radps": (t, v)})
    assert list(s) == ["ring_speed_radps"] and len(s) == 1 and "ring_speed_radps" in s
    assert s.get("drum_speed_mps") is None
    assert_frame_equal(s["ring_speed_radps"], pl.DataFrame({"t_s": t, "value": v}))
    back = pickle.loads(pickle.dumps(s))
    assert isinstance(back, LazySeries) and not back._frames
    assert_frame_equal(back["ring_speed_radps"], s["ring_speed_radps"])


def test_the_bus_is_read_in_one_burst_at_the_ticks_end():
    channel = f"burst-{time.monotonic_ns()}"
    with can.Bus(interface="virtual", channel=channel) as rx, can.Bus(interface="virtual", channel=channel) as tx:
        heard = []

        class Listener(can.Listener):
            def on_message_received(self, msg):
                heard.append(msg)

        inbox = DirectInbox(rx, [Listener()])
        for k in range(300):
            tx.send(can.Message(arbitration_id=k, data=bytes(8), is_extended_id=False))
        start = time.monotonic()
        got = inbox.drain(start + 0.1)
        assert time.monotonic() - start >= 0.1  # slept to the tick's end, then read
        assert [m.arbitration_id for m in got] == list(range(300)) and heard == got
        assert inbox.drain(0.0) == []  # the last batch: what is waiting, now
        stopped = time.monotonic()
        assert inbox.drain(stopped + 5.0, stop=lambda: True) == []
        assert time.monotonic() - stopped < 1.0  # stop() is looked at while it sleeps


def _read_back(path):
    with can.LogReader(str(path)) as r:
        return [(m.timestamp, m.arbitration_id, bytes(m.data), m.channel) for m in r]


def test_a_batch_recorded_at_once_is_recorded_as_frame_by_frame(tmp_path):
    """The batch path (``on_messages``) writes each frame as ``on_message_received`` does: in order,
    a channel the writer cannot hold (BLF: 16 bits) or cannot look up (a list) on its default one."""
    channels = ["can1", "rig-20261215", [1, 2], None, "can1", 3]
    msgs = [can.Message(timestamp=1.7e9 + i * 1e-3, arbitration_id=0x100 + i, data=bytes([i] * 8),
                        is_extended_id=False, channel=channels[i % len(channels)]) for i in range(60)]
    one, batch = Recorder(tmp_path / "one.blf"), Recorder(tmp_path / "batch.blf")
    for m in msgs:
        one.listener.on_message_received(m)
    batch.listener.on_messages(msgs[:25])
    batch.listener.on_messages(msgs[25:])
    got = _read_back(batch.close())
    assert got == _read_back(one.close())
    assert [g[1:3] for g in got] == [(m.arbitration_id, bytes(m.data)) for m in msgs]
    assert [g[3] for g in got[:6]] == [1, 0, 0, 0, 1, 3]  # can1 -> 1; too large, a list, none -> the default
    assert [m.channel for m in msgs[:6]] == channels  # the session's own messages are left alone


def test_the_direct_read_hands_the_recorder_each_ticks_frames(tmp_path):
    channel = f"rec-{time.monotonic_ns()}"
    rec = Recorder(tmp_path / "rec.blf")
    with can.Bus(interface="virtual", channel=channel) as rx, can.Bus(interface="virtual", channel=channel) as tx:
        inbox = DirectInbox(rx, [rec.listener])
        got = []
        for tick in range(3):
            for k in range(100):
                tx.send(can.Message(arbitration_id=k, data=bytes([tick] * 8), is_extended_id=False))
            got += inbox.drain(0.0)
    back = _read_back(rec.close())
    assert len(got) == 300 and [b[1:3] for b in back] == [(m.arbitration_id, bytes(m.data)) for m in got]
