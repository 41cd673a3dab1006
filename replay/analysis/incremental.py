"""The analysis as if the rig were live: the recording seen in chunks of ``chunk_s`` of log time,
lock detection on the data so far, and the same estimator as offline (``estimator.estimate``)
run causally on each event's data so far. An event's final result is the offline one, once its
drum has stopped (or the log has ended), as it would be on the rig.

``updates`` yields one ``LiveChunk`` per chunk; output code (``rerun_out.live``) only sends them.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from .analyze import DEFAULT_OPTIONS, Analysis, AnalysisOptions, EventAnalysis, event_slice
from .estimator import estimate
from .events import find_events, for_rig
from .oscillation import GrowthSeries


@dataclass(frozen=True)
class LiveChunk:
    """One chunk of the live replay, log time ``t_from_s`` to ``t_to_s``: the causal growth-rate
    estimates new in it and the events that finished in it."""
    t_from_s: float
    t_to_s: float
    growth: dict[int, GrowthSeries]  # event index -> sigma so far at the windows new in this chunk
    finished: list[EventAnalysis]  # events whose drum stopped in this chunk (the offline result)


def updates(analysis: Analysis, *, chunk_s: float = 0.1, opt: AnalysisOptions = DEFAULT_OPTIONS,
            min_samples: int = 200) -> Iterator[LiveChunk]:
    """The analysis chunk by chunk of ``chunk_s`` log seconds, as if live: each ``LiveChunk``
    has the causal growth-rate estimates new in it, and the events whose drum stopped in it (their
    offline result). ``min_samples``: samples an event needs before its first estimate."""
    rec = analysis.recording
    f = rec.frame
    t_all = f["t_s"].to_numpy()
    ring, drum = f["ring_speed_radps"].to_numpy(), f["dyno_speed_mps"].to_numpy()
    final = {ea.event.index: ea for ea in analysis.events}
    sent_until: dict[int, float] = {}
    done: set[int] = set()
    n_chunks = int(np.ceil(float(t_all[-1]) / chunk_s)) + 1
    for c in range(n_chunks):
        t0, t1 = c * chunk_s, (c + 1) * chunk_s
        upto = int(np.searchsorted(t_all, t1))
        growth, finished = {}, []
        if upto > 10:
            seen = dataclasses.replace(rec, frame=f[:upto])
            for ev in find_events(seen, for_rig(opt.events, analysis.rig)):
                ea = final.get(ev.index)
                if ea is None or ev.index in done:
                    continue
                sl = event_slice(f, ea.event, opt.oscillation)
                if upto - sl.start > min_samples:
                    est = estimate(t_all[sl], ring[sl], t_all[sl], drum[sl], ea.modes, opt.oscillation,
                                   t_to_s=float(t_all[upto - 1]))
                    g = est.growth
                    new = g.t_s > sent_until.get(ev.index, -np.inf)
                    if new.any():
                        growth[ev.index] = GrowthSeries(g.t_s[new], g.v_mps[new], g.sigma_per_s[new], g.sigma_se_per_s[new])
                        sent_until[ev.index] = float(g.t_s[new][-1])
                if ev.t_stop_s is not None or upto >= t_all.size:
                    finished.append(ea)
                    done.add(ev.index)
        if c == n_chunks - 1:  # found offline but never completed live (the log ended mid-event)
            finished += [ea for ea in analysis.events if ea.event.index not in done]
        yield LiveChunk(t0, t1, growth, finished)
