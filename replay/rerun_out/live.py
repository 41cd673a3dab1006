"""Replay as if the rig were live: the log goes out in chunks of log time, paced against the wall
clock (``pace`` x real time), with the causal estimates of ``analysis.incremental`` sent as they
come (``/event_i/sigma_per_s/live``) and each event's full result once its drum has stopped."""
from __future__ import annotations

import time

from ..analysis.analyze import DEFAULT_OPTIONS, Analysis, AnalysisOptions
from ..analysis.incremental import updates
from .send import send_event, send_gaps, send_growth, send_properties, send_signal_styles, send_signals, send_summary


def replay_live(stream, analysis: Analysis, *, pace: float, chunk_s: float = 0.1,
                opt: AnalysisOptions = DEFAULT_OPTIONS, progress=None, sleep=time.sleep) -> int:
    """Stream ``analysis.recording`` chunk by chunk; returns the number of chunks sent."""
    rec = analysis.recording
    send_properties(stream, analysis)
    send_signal_styles(stream, rec)
    t_end = float(rec.frame["t_s"][-1])
    start = time.monotonic()
    started: set[int] = set()
    n = 0
    for chunk in updates(analysis, chunk_s=chunk_s, opt=opt):
        n += 1
        send_signals(stream, rec, t_from_s=chunk.t_from_s, t_to_s=chunk.t_to_s)
        for index, g in chunk.growth.items():
            send_growth(stream, rec, index, g, first=index not in started, name="live")
            started.add(index)
        for ea in chunk.finished:
            send_event(stream, rec, ea)
        if progress is not None:
            progress(min(chunk.t_to_s, t_end), t_end)
        if pace > 0:
            lag = start + chunk.t_to_s / pace - time.monotonic()
            if lag > 0:
                sleep(lag)
    send_gaps(stream, rec)
    send_summary(stream, analysis)
    return n
