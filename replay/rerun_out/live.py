"""Replay as if the rig were live: the log goes out in chunks of ``chunk_s`` of log time, paced
against the wall clock (``pace`` x real time), and the estimates are computed incrementally
from the data seen so far: lock detection on the data so far, a *causal* band-pass and sigma_meas
over the windows completed so far; when an event's drum stops (or the log ends) the full
event analysis (model alongside, zero-phase estimate, v*) is sent, as it would be on the rig.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..analysis.analyze import Analysis, AnalysisOptions
from ..analysis.events import find_events
from ..analysis.oscillation import band_pass, growth_series
from .send import send_event, send_gaps, send_growth, send_properties, send_signal_styles, send_signals, send_summary


def replay_live(stream, analysis: Analysis, *, pace: float, chunk_s: float = 0.1,
                opt: AnalysisOptions = AnalysisOptions(), progress=None, sleep=time.sleep) -> int:
    """Stream ``analysis.recording`` chunk by chunk; returns the number of chunks sent."""
    rec = analysis.recording
    send_properties(stream, analysis)
    send_signal_styles(stream, rec)
    t_all = rec.frame["t_s"].to_numpy()
    t_end = float(t_all[-1])
    final = {ea.event.index: ea for ea in analysis.events}
    sent_until: dict[int, float] = {}
    done: set[int] = set()
    start = time.monotonic()
    n_chunks = int(np.ceil(t_end / chunk_s)) + 1
    for c in range(n_chunks):
        t0, t1 = c * chunk_s, (c + 1) * chunk_s
        send_signals(stream, rec, t_from_s=t0, t_to_s=t1)
        upto = np.searchsorted(t_all, t1)
        seen = dataclasses.replace(rec, frame=rec.frame[:upto])
        if upto > 10:
            for ev in find_events(seen, opt.events):
                if ev.index in done or ev.index not in final:
                    continue
                ea = final[ev.index]
                sl = slice(ev.i_lock, upto)
                if upto - ev.i_lock > 200:  # enough samples for a causal filter and one window
                    osc = band_pass(t_all[sl], rec.frame["ring_speed_radps"].to_numpy()[sl],
                                    ea.oscillation.frequency_hz, opt.oscillation, causal=True)
                    g = growth_series(osc, t_all[sl], rec.frame["dyno_speed_mps"].to_numpy()[sl], opt.oscillation,
                                      t_to_s=float(t_all[upto - 1]))
                    new = g.t_s > sent_until.get(ev.index, -np.inf)
                    if new.any():
                        part = dataclasses.replace(g, **{k: getattr(g, k)[new] for k in ("t_s", "v_mps", "sigma_per_s",
                                                                                           "sigma_se_per_s")})
                        send_growth(stream, rec, ev.index, part, first=ev.index not in sent_until, name="live")
                        sent_until[ev.index] = float(g.t_s[new][-1])
                if ev.t_stop_s is not None or upto >= t_all.size:
                    send_event(stream, rec, ea)  # the full estimate once the event is over
                    done.add(ev.index)
        if progress is not None:
            progress(min(t1, t_end), t_end)
        if pace > 0:
            lag = start + t1 / pace - time.monotonic()
            if lag > 0:
                sleep(lag)
    for ea in analysis.events:  # an event found offline but never completed live (log ended mid-event)
        if ea.event.index not in done:
            send_event(stream, rec, ea)
    send_gaps(stream, rec)
    send_summary(stream, analysis)
    return n_chunks
