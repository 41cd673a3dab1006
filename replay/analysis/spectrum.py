"""The ring speed's spectrogram over one braking event (frequency against time, with the drum
speed at each time), beside the model's mode frequencies at the same speeds: the torsional mode,
its shift with speed and any second mode at a glance. Computed here (scipy.signal); output code
only draws it (``rerun_out.views``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Spectrogram:
    """The ring speed's spectrogram over one event (``ring_spectrogram``), in dB below its peak,
    with the drum speed and the model's mode frequencies at each segment's time."""
    t_s: np.ndarray  # segment centres, log time
    frequency_hz: np.ndarray  # bin centres, from 0
    power_db: np.ndarray  # (frequency, time): power spectral density in dB below the event's peak (<= 0)
    v_mps: np.ndarray  # drum speed at t_s
    mode_frequency_hz: np.ndarray  # (time, modes): the model's oscillatory modes at v_mps, the growth mode first
    t_lock_s: float  # the event's lock (the picture's time origin)
    floor_db: float  # the colour scale's bottom (dB below the peak)


SEGMENT_S = 0.4  # the spectrogram's segment: 2.5 Hz resolution (drawn zero-padded 4x)


def ring_spectrogram(ea, frame, *, segment_s: float = SEGMENT_S, overlap: float = 0.9, floor_db: float = -40.0,
                     modes_above_hz: float = 1.0) -> Spectrogram | None:
    """``ea``: an ``analyze.EventAnalysis``; ``frame``: its recording's aligned frame. The ring speed
    from the lock to the event's end (gaps interpolated, a linear trend off each segment), Hann
    segments of ``segment_s`` overlapping by ``overlap``, zero-padded 4x; the frequency axis up to
    1.3x the highest mode frequency the model has over the event. None when the event is shorter
    than two segments."""
    from scipy import signal

    sl = slice(ea.event.i_lock, ea.event.i_end)
    t = frame["t_s"].to_numpy()[sl]
    ring = frame["ring_speed_radps"].to_numpy()[sl].astype(float)
    ok = np.isfinite(ring)
    if t.size < 16 or ok.sum() < 16:
        return None
    fs = 1.0 / float(np.median(np.diff(t)))
    n = max(16, int(round(segment_s * fs)))
    if t.size < 2 * n:
        return None
    ring = np.interp(t, t[ok], ring[ok])
    f, tc, p = signal.spectrogram(ring, fs=fs, window="hann", nperseg=n, noverlap=int(overlap * n), nfft=4 * n,
                                  detrend="linear", scaling="density", mode="psd")
    tc = t[0] + tc
    v = np.interp(tc, t, np.nan_to_num(frame["dyno_speed_mps"].to_numpy()[sl].astype(float)))
    modes = np.array([ea.modes.frequencies(x) for x in v]).reshape(tc.size, -1)
    modes = np.where(modes > modes_above_hz, modes, np.nan)
    top = 1.3 * float(np.nanmax(modes)) if np.isfinite(modes).any() else min(fs / 2, 60.0)
    keep = f <= min(top, fs / 2)
    p = p[keep]
    peak = float(np.max(p)) if p.size and np.max(p) > 0 else 1.0
    db = np.maximum(10.0 * np.log10(np.maximum(p, 1e-30) / peak), floor_db)
    return Spectrogram(tc, f[keep], db, v, modes, float(ea.event.t_lock_s), floor_db)
