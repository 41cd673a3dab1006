"""What a batch keeps of an event's time series for the comparison's overlays (batch_traces.py)."""
from __future__ import annotations

import json

import numpy as np

from rigreplay.replay.batch_traces import EventTrace, from_plain, min_max, to_plain


def test_min_max_keeps_every_buckets_extremes_in_time_order():
    t = np.linspace(0.0, 10.0, 20001)
    y = np.exp(0.2 * t) * np.sin(2 * np.pi * 31.0 * t)  # a growing 31 Hz oscillation, 2 kHz
    tk, yk = min_max(t, y, 3000)
    assert tk.size <= 3000 and np.all(np.diff(tk) > 0)
    assert set(tk) <= set(t)  # samples, never made-up points
    # the envelope survives: the largest swing of every 0.1 s is kept exactly
    for a in np.arange(0.0, 10.0, 0.1):
        m, mk = (t >= a) & (t < a + 0.1), (tk >= a) & (tk < a + 0.1)
        assert yk[mk].max() == np.max(y[m]) and yk[mk].min() == np.min(y[m])


def test_min_max_leaves_a_short_series_alone():
    t, y = np.arange(5.0), np.array([1.0, -1.0, 2.0, np.nan, 0.5])
    tk, yk = min_max(t, y, 10)
    assert np.array_equal(tk, t) and np.array_equal(yk, y, equal_nan=True)


def test_a_trace_survives_the_cache_json_with_its_gaps():
    arr = np.array([0.0, np.nan, 1.5])
    tr = EventTrace("a/b.blf", "tire2", 1, arr, arr, arr, arr, arr, arr)
    back = from_plain(json.loads(json.dumps(to_plain(tr))))
    assert back.label == "b.blf #1 (tire2)"
    assert np.array_equal(back.ring_speed_radps, arr, equal_nan=True) and back.event == 1
