"""A long log read in its events' spans (replay/logs.py, decoders/spans.py, analysis/event_spans.py):
the same events, v* and times as the whole-log read of the same file (the independent route),
from a recording that holds only the spans."""
from __future__ import annotations

import numpy as np
import pytest

from rigreplay.decoders.align import steps
from rigreplay.decoders.time_filter import StepTally, inside
from rigreplay.replay.logs import LogOptions, is_long, open_log

from ..conftest import SAMPLES

MULTIPLEXED = {"test_phase"}  # RigStatus.TestPhase is on every other frame: its tally is the message's


@pytest.fixture(scope="module")
def multi(multi_event_blf):
    """Two events with 30 s at rest after each (about 71 s): the whole log and its spans, analyzed."""
    return multi_event_blf, both(multi_event_blf)


def both(path, **kw):
    out = {}
    for mode in ("whole", "spans"):
        opt = LogOptions(read=mode, **kw)
        out[mode] = open_log(path, opt).analysis()
    return out


def same_events(a, b):
    ea, eb = a.summary().events, b.summary().events
    assert len(ea) == len(eb) >= 1
    for x, y in zip(ea, eb, strict=True):
        assert (x.t_brake_s, x.t_lock_s, x.t_rest_s, x.t_stop_s) == (y.t_brake_s, y.t_lock_s, y.t_rest_s, y.t_stop_s)
        assert x.v_star_measured_status == y.v_star_measured_status and x.model_status == y.model_status
        for f in ("v_star_measured_mps", "v_star_model_mps", "v0_mps", "v_lock_mps", "peak_sigma_measured_per_s"):
            u, v = getattr(x, f), getattr(y, f)
            assert (u is None and v is None) or u == pytest.approx(v, rel=1e-9, abs=1e-12), f
    return ea


@pytest.mark.slow
def test_the_spans_give_the_whole_logs_events_from_a_fraction_of_its_rows(multi):
    _, got = multi
    whole, spans = got["whole"], got["spans"]
    events = same_events(whole, spans)
    assert len(events) == 2 and all(e.v_star_measured_status == "measured" for e in events)
    rw, rs = whole.recording, spans.recording
    assert rw.spans is None and rs.spans.shape == (2, 2)
    assert rs.frame.height < 0.2 * rw.frame.height  # only the spans were read
    assert rs.start_epoch_s == rw.start_epoch_s and rs.duration_s == rw.duration_s
    # each event (apply to stop) inside its span; the rows are the whole log's rows there
    for e, (a, b) in zip(events, rs.spans, strict=True):
        assert a < e.t_brake_s and e.t_stop_s < b
        t_w = rw.frame["t_s"].to_numpy()
        m = (t_w >= a + 0.5) & (t_w <= b - 0.5)
        t_s = rs.frame["t_s"].to_numpy()
        k = (t_s >= a + 0.5) & (t_s <= b - 0.5)
        np.testing.assert_array_equal(t_s[k], t_w[m])
        np.testing.assert_array_equal(rs.frame["ring_speed_radps"].to_numpy()[k],
                                      rw.frame["ring_speed_radps"].to_numpy()[m])
    # no spurious gaps at the span boundaries; the whole log's lost samples still said
    assert rs.gaps == rw.gaps == {}
    assert not [n for n in spans.notes if "gap" in n]
    assert {r: n for r, n in rs.dropped.items() if r not in MULTIPLEXED} == \
        {r: n for r, n in rw.dropped.items() if r not in MULTIPLEXED}
    assert sum(rw.dropped.values()) > 0


@pytest.mark.slow
def test_without_a_brake_channel_the_hub_finds_the_spans(multi, tmp_path):
    path, _ = multi
    cmap = tmp_path / "nobrake.toml"
    cmap.write_text("[roles.brake_torque_nm]\nsources = []\n[roles.brake_pressure_pa]\nsources = []\n")
    got = both(path, channels=cmap)
    assert "brake_torque_nm" not in got["spans"].recording.series
    same_events(got["whole"], got["spans"])
    assert got["spans"].recording.frame.height < 0.2 * got["whole"].recording.frame.height


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tire2_v10.blf", "tire2_truncated.blf"])
def test_an_event_at_the_logs_start_or_end(name):
    """tire2_v10 brakes 3 s in (its span starts before the log); the truncated log ends mid-event."""
    got = both(SAMPLES / name)
    events = same_events(got["whole"], got["spans"])
    if name == "tire2_truncated.blf":
        assert events[-1].t_stop_s is None
    assert got["spans"].summary().warnings == got["whole"].summary().warnings  # the damage still said


def test_inside_and_the_step_tally_match_the_whole_series():
    rng = np.random.default_rng(1)
    t = np.cumsum(0.002 + 1e-5 * rng.standard_normal(20000))
    t = np.delete(t, [100, 5000, 5001, 12000])  # one lost sample, two in a row (a gap of 3 periods: a drop)
    t[15000:] += 0.5  # a gap
    bounds = np.array([1.0, 2.0, 10.0, 11.0])
    np.testing.assert_array_equal(inside(t, bounds), ((t >= 1) & (t < 2)) | ((t >= 10) & (t < 11)))
    tally = StepTally()
    for part in np.array_split(t, 37):
        tally.add(part)
    tally.close()
    gi, _, lost = steps(t)
    assert tally.dropped == lost >= 2
    np.testing.assert_array_equal(np.array(tally.gaps), np.column_stack([t[gi], t[gi + 1]]))
    assert (tally.first_s, tally.last_s) == (t[0], t[-1])


def test_the_sample_logs_are_not_long():
    assert not any(is_long(p) for p in SAMPLES.glob("*.blf"))


def test_long_is_the_blf_headers_count_or_else_the_size(tmp_path):
    """A BLF by the object count its header declares; a gzipped one (its header compressed) and a
    text log by their size at TEXT_BYTES_PER_FRAME; an MCAP never (read whole); a folder is no log."""
    import os
    import struct

    from rigreplay.decoders.fast_can.blf_containers import FILE_HEADER
    from rigreplay.replay.logs import LONG_LOG_FRAMES, TEXT_BYTES_PER_FRAME

    head = list(FILE_HEADER.unpack_from((SAMPLES / "tire2_v10.blf").read_bytes()))
    for n, want in ((LONG_LOG_FRAMES - 1, False), (LONG_LOG_FRAMES, True)):
        head[12] = n
        (tmp_path / "h.blf").write_bytes(struct.pack(FILE_HEADER.format, *head))
        assert is_long(tmp_path / "h.blf") is want
    big = LONG_LOG_FRAMES * TEXT_BYTES_PER_FRAME
    for name in ("big.blf.gz", "big.asc", "big.mcap"):
        with open(tmp_path / name, "wb") as f:  # sparse: no disk taken
            os.truncate(f.fileno(), big)
    assert [is_long(tmp_path / n) for n in ("big.blf.gz", "big.asc", "big.mcap")] == [True, True, False]
    assert not is_long(tmp_path)
