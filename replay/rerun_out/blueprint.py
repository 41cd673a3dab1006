"""The default layout, made to read in a small window (the native viewer's screenshot at
1600 x 1000 px is 800 x 500 points): a tab per braking event and one for the summary, above a
tab per whole-log plot (drum speed, brake torque, hub and ring speed, load: one unit per plot,
the full width for its time ticks, ranged to its data, every event's brake / lock / stop
marked). An event's tab: its time plots stacked on one time axis (ring speed measured vs model,
the residual, the growth rates), beside sigma against drum speed and the ring speed's
spectrogram. Legends are off: each title says what is drawn and in which colour, short enough
to fit."""
from __future__ import annotations

from dataclasses import dataclass, field

import rerun.blueprint as rrb

from .layout import (EVENTS, RESIDUAL, RING, SIGMA, SIGMA_OF_SPEED, SIGNAL_VIEWS, SIGNALS, SPECTROGRAM,
                     SUMMARY, TIMELINE, VERDICT, event_root)


@dataclass(frozen=True)
class EventSpan:
    """One event's tab: the log times (s) its views span, the ranges and titles they are drawn with."""
    index: int
    t_from_s: float  # log time the event's views start at (just before the lock)
    t_to_s: float  # and end at (the drum stop, or the log's end)
    sigma_range_per_s: tuple[float, float] | None = None  # the growth-rate view's y range
    rms_ratio: float | None = None  # RMS(measured - model) / RMS(measured), the residual's title says it
    v_max_mps: float = 10.0  # the sigma(v) picture's speed axis ends here (picture.SigmaOfSpeed)
    title: str = ""  # the tab's name: the event and its answer (verdict.tab_name)
    headline: str = "the answer"  # the answer line's title: v* measured, the model's, the warnings (verdict.headline)


@dataclass(frozen=True)
class Layout:
    """What the default blueprint is built from: each event's span and the whole-log views' y ranges."""
    spans: list[EventSpan]
    signal_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)  # whole-log view key -> y range


def _series(name: str, *, contents, axis_y=None, **kw) -> rrb.TimeSeriesView:
    """A time-series view without a legend (its title says what is drawn)."""
    return rrb.TimeSeriesView(name=name, origin="/", contents=contents, plot_legend=rrb.PlotLegend(visible=False),
                              axis_y=axis_y, **kw)


def _ranged(span: EventSpan) -> dict:
    """The x axis of a view shown over the event, and only its data in range."""
    lo, hi = rrb.TimeRangeBoundary.absolute(seconds=span.t_from_s), rrb.TimeRangeBoundary.absolute(seconds=span.t_to_s)
    return {"axis_x": rrb.TimeAxis(view_range=rrb.TimeRange(start=lo, end=hi)),
            "time_ranges": rrb.VisibleTimeRange(TIMELINE, start=lo, end=hi)}


def _event_views(span: EventSpan) -> rrb.Horizontal:
    root, rng = event_root(span.index), _ranged(span)
    rms = "" if span.rms_ratio is None else f", RMS {100 * span.rms_ratio:.1f} % over 1 s"
    times = rrb.Vertical(
        _series("ring speed [rad/s]: measured blue (samples), model red",
                contents=[f"{root}/{RING}/**"], **rng),
        _series(f"residual: measured − model [rad/s]{rms}", contents=[f"{root}/{RESIDUAL}/**"], **rng),
        _series("growth rate σ [1/s]: measured blue (windows), model red", contents=[f"{root}/{SIGMA}/**"],
                axis_y=rrb.ScalarAxis(range=span.sigma_range_per_s) if span.sigma_range_per_s else None, **rng),
        row_shares=[2.2, 1.0, 1.8],  # SIGMA_PLOT_PT follows the last
    )
    from .plot2d import scene_bounds
    from .views import SPECTRUM_BOUNDS

    (x0, x1), (y0, y1) = scene_bounds(span.v_max_mps)
    pictures = rrb.Vertical(
        rrb.Spatial2DView(name="σ(v): model red, measured blue", origin=f"{root}/{SIGMA_OF_SPEED}",
                          visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1])),
        rrb.Spatial2DView(name="spectrogram, model modes", origin=f"{root}/{SPECTROGRAM}",
                          visual_bounds=rrb.VisualBounds2D(x_range=list(SPECTRUM_BOUNDS[0]),
                                                           y_range=list(SPECTRUM_BOUNDS[1]))),
    )
    verdict = rrb.TextDocumentView(name=span.headline, origin=f"{root}/{VERDICT}")
    return rrb.Vertical(verdict, rrb.Horizontal(times, pictures, column_shares=[3, 2]), row_shares=[0.8, 6],
                        name=span.title or f"event {span.index}")


def _signal_view(key: str, ranges: dict) -> rrb.TimeSeriesView:
    from .views import signal_view_contents

    return _series(SIGNAL_VIEWS[key][0], contents=signal_view_contents(key),
                   axis_y=rrb.ScalarAxis(range=ranges[key]) if key in ranges else None)


def build_blueprint(spans: list[EventSpan] | Layout) -> rrb.Blueprint:
    """The viewer's layout: a tab per event (its ring speed beside the model, residual,
    spectrogram, growth rate against time and speed), a summary tab, the whole-log signals."""
    layout = spans if isinstance(spans, Layout) else Layout(list(spans))
    tabs = [_event_views(s) for s in layout.spans]
    if not tabs:
        tabs = [_series("ring speed [rad/s] (no braking event)", contents=[f"{SIGNALS}/ring_speed_radps"])]
    tabs.append(rrb.Horizontal(rrb.TextDocumentView(name="Summary", origin=SUMMARY),
                               rrb.TextLogView(name="Events", origin=EVENTS), column_shares=[3, 2], name="summary"))
    every = rrb.TimeSeriesView(name="the log's own signals (DBC names, DBC units)", origin="/", contents=["/log/**"],
                               plot_legend=rrb.PlotLegend(visible=True))  # (log_signals.py: many, in many units)
    bottom = rrb.Tabs(*(_signal_view(k, layout.signal_ranges) for k in SIGNAL_VIEWS), every, active_tab=0)
    return rrb.Blueprint(
        rrb.Vertical(rrb.Tabs(*tabs, active_tab=0), bottom, row_shares=[4, 1]),
        rrb.TimePanel(timeline=TIMELINE, play_state="paused", state="collapsed"),
        collapse_panels=True,
    )


def event_spans(analysis) -> list[EventSpan]:
    """The span of every event of ``analysis``: from 0.1 s before the lock to 0.1 s after the drum
    stop (or the log's end), with its views' ranges and its tab's title and answer line."""
    from ..analysis.picture import sigma_of_speed

    from .send import warning_texts
    from .verdict import headline, tab_name

    warned = warning_texts(analysis)
    end = analysis.recording.duration_s
    out = []
    for e in analysis.events:
        ev, said = e.event, e.summary()
        stop = ev.t_stop_s if ev.t_stop_s is not None else end
        out.append(EventSpan(ev.index, max(0.0, ev.t_lock_s - 0.1), min(end, stop + 0.1),
                             sigma_range(e.model.sigma_per_s, e.growth.sigma_per_s), e.model_rms_error_ratio,
                             sigma_of_speed(e).v_max_mps, tab_name(said), headline(said, warnings=warned)))
    return out


def signal_ranges(recording) -> dict[str, tuple[float, float]]:
    """Each whole-log view's y range: its signals' values with a margin (the marks span the same)."""
    from ..analysis.picture import value_span

    out = {}
    for key, (_, roles) in SIGNAL_VIEWS.items():
        span = value_span(*(recording.series[r]["value"].to_numpy() for r in roles if r in recording.series))
        if span is not None:
            out[key] = span
    return out


# The viewer's plots (egui_plot) draw the y grid at powers of ten and label a line only where the
# lines sit about 20 pt apart or more: a short plot ranged to its data (sigma over -3..8 in the
# growth-rate view's 50 pt) shows one label, 0. The views that must be read get a range in which
# N_TICKS labelled lines fit (ticked_range), for the plot's height in the smallest window laid
# out for (800 x 500 pt; measured on the native viewer's screenshot).
TICK_SPACING_PT = 24.0  # labelled lines at least this far apart
TICK_EDGE_PT = 7.0  # an outer tick at least this far inside (its label's half height)
N_TICKS = 3
MIN_DATA_SHARE = 1 / 3  # never squash the data below this share of the plot for ticks
SIGMA_PLOT_PT = 68.0  # the growth-rate view's plot height at 800 x 500 pt (row_shares below)


def ticked_range(lo: float, hi: float, *, height_pt: float, n_ticks: int = N_TICKS) -> tuple[float, float]:
    """The narrowest range holding [lo, hi] with ``n_ticks`` multiples of one power of ten that
    the viewer labels in a plot ``height_pt`` tall (TICK_SPACING_PT apart, TICK_EDGE_PT inside the
    edges), the data at least MIN_DATA_SHARE of it; else with one tick fewer (down to 2); else
    [lo, hi] itself."""
    import math

    span = hi - lo
    if not (math.isfinite(span) and span > 0):
        return (lo, hi)
    top = math.floor(math.log10(span)) + 2
    for n in range(n_ticks, 1, -1):
        fits = []
        for k in range(top - 4, top + 1):
            step = 10.0 ** k
            w_max = height_pt * step / TICK_SPACING_PT  # the widest range that still labels this step
            edge = TICK_EDGE_PT * w_max / height_pt
            for a in range(math.floor(lo / step) - n, math.ceil(hi / step) + 2):
                r0, r1 = min(lo, a * step - edge), max(hi, (a + n - 1) * step + edge)
                if r1 - r0 <= w_max and span >= MIN_DATA_SHARE * (r1 - r0):
                    fits.append((r1 - r0, abs(r0 + r1 - lo - hi), r0, r1))  # narrowest, then centred
        if fits:
            return min(fits)[2:]
    return (lo, hi)


def sigma_range(*series, margin: float = 0.15, height_pt: float = SIGMA_PLOT_PT) -> tuple[float, float] | None:
    """The growth-rate view's y range: over the model's and the measured sigma (not their 2-se
    band, which early in a live replay reaches -10 and would squash the curves), sigma = 0 inside,
    widened where needed so that the viewer labels N_TICKS ticks in it (``ticked_range``)."""
    import numpy as np

    vals = np.concatenate([np.asarray(x, float).ravel() for x in series])
    vals = vals[np.isfinite(vals)]
    if not vals.size:
        return None
    lo, hi = min(float(vals.min()), 0.0), max(float(vals.max()), 0.0)
    pad = margin * max(hi - lo, 0.5)
    return ticked_range(lo - pad, hi + pad, height_pt=height_pt)


def for_analysis(analysis) -> rrb.Blueprint:
    """The layout for one analyzed recording."""
    return build_blueprint(Layout(event_spans(analysis), signal_ranges(analysis.recording)))
