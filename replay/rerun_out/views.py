"""The event's residual and spectrogram views and the event marks of every time plot, from the
data objects of ``analysis.picture`` and ``analysis.spectrum`` (nothing is computed here but
where things are drawn):

- the residual: measured - model ring speed as a series, +-its RMS over the span the summary's
  ratio uses, and 0;
- the spectrogram: a 2-D image (time after lock across, frequency up, colour: dB below the
  event's peak) with the model's mode frequencies drawn over it, axes with time (and the drum
  speed then) and frequency ticks;
- the marks: a vertical line at each brake / lock / rest / stop, in each time plot of the event
  and of the whole log, spanning the plot's data (so the plot is ranged to it, never clipped).
"""
from __future__ import annotations

import numpy as np
import rerun as rr

from ..analysis.picture import event_marks, ring_residual, value_span
from ..analysis.spectrum import SEGMENT_S, ring_spectrogram
from .layout import (MARK_COLORS, MARKS, MEASURED, MODEL, RESIDUAL, RING, SIGMA, SIGNAL_VIEWS, SIGNALS, SPECTROGRAM,
                     ZERO, event_root, marks_path)
from .send import scalars, style

AXIS = (160, 160, 160)
SECOND_MODE = (255, 127, 14)
SPECTRUM_W, SPECTRUM_H = 420.0, 120.0  # the spectrogram's scene size (about its view's size in points)
# its view's visual bounds: the scene with room for the labels around it
SPECTRUM_BOUNDS = ((-75.0, SPECTRUM_W + 45.0), (-SPECTRUM_H - 30.0, 46.0))
# viridis at 0, 0.25, 0.5, 0.75, 1 (interpolated between): the colour of dB below the peak
VIRIDIS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], float)


def send_marks(stream, rec, view_root: str, marks, span) -> None:
    """Vertical lines at ``marks`` (``picture.TimeMark``) from ``span[0]`` to ``span[1]``, one
    series per kind (NaN between lines), in the plot whose series live below ``view_root``."""
    if span is None:
        return
    lo, hi = span
    for kind in MARK_COLORS:
        ts = [m.t_s for m in marks if m.kind == kind]
        if not ts:
            continue
        path = marks_path(view_root, kind)
        rr.log(path, rr.SeriesLines(names=kind, colors=[MARK_COLORS[kind]], widths=[1.0],
                                    aggregation_policy="MinMax"), static=True, recording=stream)
        t = np.repeat(np.asarray(ts, float), 3) + np.tile([0.0, 1e-6, 2e-6], len(ts))
        scalars(stream, rec, path, t, np.tile([lo, hi, np.nan], len(ts)))


def send_residual(stream, rec, root: str, r) -> None:
    """``r``: a ``picture.Residual``."""
    base = f"{root}/{RESIDUAL}"
    style(stream, f"{base}/residual", "measured - model [rad/s]", MEASURED, width=1.2)
    scalars(stream, rec, f"{base}/residual", r.t_s, r.residual_radps)
    style(stream, f"{base}/zero", "0", ZERO, width=0.8)
    scalars(stream, rec, f"{base}/zero", [r.t_s[0], r.t_s[-1]], [0.0, 0.0])
    if r.rms_radps is not None:
        t1 = min(float(r.t_s[0]) + r.span_s, float(r.t_s[-1]))
        for name, sign in (("rms_upper", 1.0), ("rms_lower", -1.0)):
            style(stream, f"{base}/{name}", f"+-RMS over {r.span_s:g} s [rad/s]", MODEL, width=1.0)
            scalars(stream, rec, f"{base}/{name}", [r.t_s[0], t1], [sign * r.rms_radps] * 2)


def _colors(db: np.ndarray, floor_db: float) -> np.ndarray:
    x = np.clip(1.0 - db / floor_db, 0.0, 1.0) * (len(VIRIDIS) - 1)
    i = np.minimum(x.astype(int), len(VIRIDIS) - 2)
    f = (x - i)[..., None]
    return (VIRIDIS[i] * (1 - f) + VIRIDIS[i + 1] * f).astype(np.uint8)


def _step(span: float, n_max: int, steps=(0.1, 0.25, 0.5, 1, 2, 5, 10, 20, 50, 100)) -> float:
    return next((s for s in steps if span / s <= n_max), steps[-1])


def _labels(stream, path: str, xy, labels, color=AXIS) -> None:
    rr.log(path, rr.Points2D(xy, labels=labels, radii=[0.5], colors=[color], show_labels=True), static=True,
           recording=stream)


def send_spectrogram(stream, root: str, s) -> None:
    """``s``: an ``analysis.spectrum.Spectrogram``, drawn in a scene of SPECTRUM_W x SPECTRUM_H (y down)."""
    base = f"{root}/{SPECTROGRAM}"
    dt = float(np.median(np.diff(s.t_s))) if s.t_s.size > 1 else 0.01
    df = float(s.frequency_hz[1] - s.frequency_hz[0])
    t0, t1 = float(s.t_s[0] - dt / 2 - s.t_lock_s), float(s.t_s[-1] + dt / 2 - s.t_lock_s)
    f_top = float(s.frequency_hz[-1] + df / 2)
    sx, sy = SPECTRUM_W / max(t1, 1e-3), SPECTRUM_H / f_top  # scene units per s and per Hz; x = 0 at the lock

    rr.log(f"{base}/image", rr.Image(_colors(s.power_db[::-1], s.floor_db)), static=True, recording=stream)
    rr.log(f"{base}/image", rr.Transform3D(translation=[t0 * sx, -f_top * sy, 0.0], scale=[dt * sx, df * sy, 1.0]),
           static=True, recording=stream)
    x = (s.t_s - s.t_lock_s) * sx
    for j in range(s.mode_frequency_hz.shape[1]):
        f = s.mode_frequency_hz[:, j]
        ok = np.isfinite(f)
        if ok.sum() < 2:
            continue
        color = MODEL if j == 0 else SECOND_MODE
        rr.log(f"{base}/modes/{j}", rr.LineStrips2D([np.c_[x[ok], -f[ok] * sy]], colors=[color], radii=[-1.5]),
               static=True, recording=stream)
        idx = np.flatnonzero(ok)
        k = int(idx[len(idx) // 4 if j % 2 == 0 else 3 * len(idx) // 4])  # labels sit below their point
        _labels(stream, f"{base}/modes/{j}/label", [[x[k], -f[k] * sy + (-40 if j == 0 else 6)]],
                [f"mode {j + 1} {f[k]:.0f} Hz"], color)
    rr.log(f"{base}/axes", rr.LineStrips2D([[[0, -f_top * sy], [0, 0], [t1 * sx, 0]]], colors=[AXIS], radii=[-1.0]),
           static=True, recording=stream)
    # ticks: time after lock, with the drum speed then below it; frequency up the left side
    ts = np.arange(0.0, t1 + 1e-9, _step(t1, 2.5))
    v = np.interp(ts + s.t_lock_s, s.t_s, s.v_mps)
    fs = np.arange(_step(f_top, 4), f_top + 1e-9, _step(f_top, 4))
    _labels(stream, f"{base}/ticks", [[t * sx, 14] for t in ts] + [[-30, -f * sy] for f in fs],
            [f"+{t:g} s, {x:.1f} m/s" for t, x in zip(ts, v, strict=True)] + [f"{f:g} Hz" for f in fs])
    _labels(stream, f"{base}/colour_label", [[SPECTRUM_W / 2, -f_top * sy - 30]],
            [f"colour: dB below the peak, 0 yellow to {s.floor_db:g} purple"])



def send_event_views(stream, rec, ea) -> None:
    """The residual, the spectrogram and every time plot's marks of one ``EventAnalysis``."""
    from .blueprint import sigma_range

    root = event_root(ea.event.index)
    f = rec.frame
    r = ring_residual(ea, f)
    send_residual(stream, rec, root, r)
    s = ring_spectrogram(ea, f)
    if s is not None:
        send_spectrogram(stream, root, s)
    else:  # said in its view, not an unexplained "No data available"
        after = ea.event.t_stop_s if ea.event.t_stop_s is not None else float(f["t_s"][ea.event.i_end - 1])
        _labels(stream, f"{root}/{SPECTROGRAM}/none", [[SPECTRUM_W / 2, -SPECTRUM_H / 2]],
                [f"no spectrogram: the event holds\n{after - ea.event.t_lock_s:.2f} s after the lock;\n"
                 f"two {SEGMENT_S:g} s segments are needed"])
    marks = event_marks(ea.event)
    sl = slice(ea.event.i_lock, ea.event.i_end)
    spans = {RING: value_span(f["ring_speed_radps"].to_numpy()[sl], ea.model.ring_speed_radps),
             RESIDUAL: value_span(r.residual_radps, [r.rms_radps or 0.0, -(r.rms_radps or 0.0)]),
             SIGMA: sigma_range(ea.model.sigma_per_s, ea.growth.sigma_per_s)}
    for view, span in spans.items():
        send_marks(stream, rec, f"{root}/{view}", marks, span)
    for key, (_, roles) in SIGNAL_VIEWS.items():
        values = [rec.series[x]["value"].to_numpy() for x in roles if x in rec.series]
        send_marks(stream, rec, f"{MARKS}/{key}", marks, value_span(*values) if values else None)


def signal_view_contents(key: str) -> list[str]:
    """What a whole-log time plot shows: its signals and its marks."""
    return [f"{SIGNALS}/{x}" for x in SIGNAL_VIEWS[key][1]] + [f"{MARKS}/{key}/**"]
