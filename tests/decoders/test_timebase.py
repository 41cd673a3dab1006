"""Arrival stamps rebuilt into sample times (decoders/timebase.py): a loaded receiver that wakes
every 1-39 ms and stamps what has come in, 20 us apart; the sample times it had are known here by
construction. And end to end: the sample log re-stamped that way analyzes to the v* of the log
itself, with the timestamps_jitter warning."""
from __future__ import annotations

import numpy as np
import pytest

from rigreplay.decoders.timebase import inspect, is_regular, periodic_times

from ..conftest import SAMPLES


def bunched(true_s: np.ndarray, rng, *, wake_max_s=0.039, spacing_s=2e-5) -> np.ndarray:
    """What a receiver that wakes at random (1 ms .. wake_max_s apart) stamps: each frame the first
    wake at or after it was sent, the frames of one wake ``spacing_s`` apart."""
    wake = true_s[0] + np.cumsum(rng.uniform(0.001, wake_max_s, int((true_s[-1] - true_s[0]) / 0.001) + 10))
    idx = np.searchsorted(wake, true_s)
    _, first = np.unique(idx, return_index=True)
    pos = np.arange(true_s.size) - np.repeat(first, np.diff(np.append(first, true_s.size)))
    return wake[idx] + pos * spacing_s


def test_bunched_stamps_are_put_back_on_the_channels_period():
    rng = np.random.default_rng(4)
    true = 0.25 + 1e-3 * np.arange(20000)
    arrived = bunched(true, rng)
    j = inspect(arrived)
    assert j.bunched_share > 0.8 and not is_regular(j)
    t, info = periodic_times(arrived)
    assert info.rebuilt and info.period_s == pytest.approx(1e-3, rel=1e-4)
    # the times again, up to the receiver's latency: the steps exact, under 1 ms of drift over 20 s
    # (where the stamps held holes of up to 39 ms and bunches of dozens of frames)
    assert np.abs(np.diff(t) - 1e-3).max() < 1e-6
    assert np.abs((t - t[0]) - (true - true[0])).max() < 1e-3


def test_regular_stamps_with_lost_frames_and_jitter_are_left_as_they_are():
    rng = np.random.default_rng(5)
    true = 1e-3 * np.arange(5000)
    kept = true[rng.random(true.size) > 0.01]
    stamps = np.sort(kept + rng.normal(0, 25e-6, kept.size))
    t, info = periodic_times(stamps)
    assert not info.rebuilt and t is stamps


@pytest.mark.slow
def test_the_sample_log_re_stamped_on_arrival_analyzes_to_its_own_v_star(tmp_path, tire2_analysis):
    import can

    from rigreplay.replay.logs import analyze_log

    rng = np.random.default_rng(6)
    msgs = list(can.BLFReader(str(SAMPLES / "tire2_v10.blf")))
    stamps = np.array([m.timestamp for m in msgs])
    arrived = bunched(stamps, rng, spacing_s=1e-6)  # every frame of the bus through one loaded receiver
    out = tmp_path / "arrival.blf"
    with can.BLFWriter(str(out)) as w:
        for m, t in zip(msgs, arrived, strict=True):
            m.timestamp = float(t)
            w.on_message_received(m)
    import json

    meta = json.loads((SAMPLES / "tire2_v10.blf.manifest.json").read_text())
    meta.update({k: str(SAMPLES / meta[k]) for k in ("tire_file", "rig_file", "dbc")})
    (tmp_path / "arrival.blf.manifest.json").write_text(json.dumps(meta))
    a = analyze_log(out)
    codes = {c.code for c in a.checks}
    assert "timestamps_jitter" in codes
    (e,), (ref,) = a.summary().events, tire2_analysis.summary().events
    assert e.v_star_measured_status == "measured"
    assert abs(e.v_star_measured_mps - ref.v_star_measured_mps) < 0.05


def _delayed(true_s: np.ndarray, rng, *, calm_s=2e-4, hold_share=0.1, hold_s=0.02) -> np.ndarray:
    """A receiver on a busy machine: each frame stamped 0..calm_s after it was sent, except that
    now and then (``hold_share`` of the frames) the receiver is held for up to ``hold_s`` and
    stamps what came in meanwhile on waking (in order, 1 us apart)."""
    out = true_s + rng.uniform(0, calm_s, true_s.size)
    for i in np.flatnonzero(rng.random(true_s.size) < hold_share):
        wake = out[i] + rng.uniform(0, hold_s)
        j = np.searchsorted(out, wake)
        out[i:j] = wake + 1e-6 * np.arange(j - i)
    return np.maximum.accumulate(out)


def test_lost_frames_are_counted_where_arrivals_hide_them():
    """1 % of the frames lost, the rest stamped late now and then (as measured in a recording of
    ``live`` beside 6 busy processes: a few % of the steps bunched, the spread a fifth of the
    period, holes of 4 periods): the rebuilt times within a tenth of the period of
    the true ones for 99 % of the samples, the period within 1e-6 (a line fitted to the stamps,
    losses ignored, was 1 % off and misplaced samples by periods)."""
    rng = np.random.default_rng(8)
    sent = 0.3 + 5e-3 * np.arange(4000)  # a 200 Hz drum channel, 20 s
    kept = sent[rng.random(sent.size) > 0.01]
    arrived = _delayed(kept, rng)
    t, info = periodic_times(arrived)
    assert info.rebuilt and info.period_s == pytest.approx(5e-3, rel=1e-6)
    err = (t - t[0]) - (kept - kept[0])
    assert np.quantile(np.abs(err - np.median(err)), 0.99) < 0.1 * 5e-3
    # the count: a delayed bunch that ends the log looks like frames lost
    assert abs(info.dropped - (sent.size - kept.size)) <= 0.2 * (sent.size - kept.size)


def test_a_channel_sent_on_change_is_not_put_on_a_period():
    """Stamps as irregular as a channel sent when its value changes (exponential gaps): no period
    locks their envelope, and they are left as they are."""
    rng = np.random.default_rng(9)
    stamps = np.cumsum(rng.exponential(0.01, 3000))
    t, info = periodic_times(stamps)
    assert not info.rebuilt and t is stamps


def test_a_frame_counter_gives_the_sample_numbers_the_stamps_hide():
    """An 8-bit counter stepping by one per frame sent (a skip per frame lost): with it the rebuilt
    times are the true ones wherever the stamps are (every loss, even inside a bunch, placed);
    an encoder's tooth count (steps of several) is not taken for one."""
    from rigreplay.decoders.counters import frame_counter

    rng = np.random.default_rng(10)
    sent = 0.2 + 1e-3 * np.arange(6000)
    n = np.arange(sent.size)
    keep = rng.random(sent.size) > 0.01
    kept, arrived = sent[keep], bunched(sent[keep], rng)
    table = {"t_s": arrived, "RingCnt": (n[keep] % 256).astype(float), "Teeth": (3 * n[keep] % 256).astype(float)}
    k = frame_counter(table, {"RingCnt": (0.0, 255.0, 1.0)}, arrived)
    np.testing.assert_array_equal(k, n[keep] - n[keep][0])
    t, info = periodic_times(arrived, counter=k)
    assert info.rebuilt and info.counter and info.dropped == int((~keep[n[keep][0]:n[keep][-1] + 1]).sum())
    assert np.abs(np.diff(t - kept)).max() < 1e-6  # every sample where it was sent, up to one constant latency
    assert frame_counter({"t_s": arrived, "TeethCount": table["Teeth"]}, {}, arrived) is None


def test_a_frame_counter_across_a_pause_keeps_each_stretch_on_its_own_line():
    """The DAQ stops for 2 s (its counter with it) and sends on: the stretch after the pause is
    not put where the counter alone would put it (2 s early)."""
    rng = np.random.default_rng(11)
    sent = np.concatenate([1e-3 * np.arange(3000), 5.0 + 1e-3 * np.arange(3000)])
    n = np.arange(sent.size)
    arrived = bunched(sent, rng)
    t, info = periodic_times(arrived, counter=n.astype(float))  # (the unwrapped count: counters.frame_counter)
    assert info.rebuilt and info.counter and info.dropped == 0
    err = t - sent
    for part in (err[:3000], err[3000:]):  # each stretch exact, up to its own latency
        assert np.abs(np.diff(part)).max() < 1e-6
    assert abs(err[3000] - err[0]) < 1e-3  # the pause kept: 5 s after the start, not 3 s
