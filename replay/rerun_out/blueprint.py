"""The default layout: per braking event (a tab each when there are several) the ring speed
after lock (measured vs model, band, envelope) above the growth rates and sigma against drum
speed, every time axis ranged to that event; drum speed, wheel and ring speed, load and brake
below over the whole log (one unit per plot); the summary and the event log on the right."""
from __future__ import annotations

from dataclasses import dataclass

import rerun.blueprint as rrb

from .layout import EVENTS, SIGNALS, SUMMARY, TIMELINE, event_root


@dataclass(frozen=True)
class EventSpan:
    index: int
    t_from_s: float  # log time the event's views start at (just before the lock)
    t_to_s: float  # and end at (the drum stop, or the log's end)
    sigma_range_per_s: tuple[float, float] | None = None  # the growth-rate view's y range


def _series(**kw) -> rrb.TimeSeriesView:
    """A time-series view with its legend in the top-right corner, out of the data's way."""
    return rrb.TimeSeriesView(plot_legend=rrb.PlotLegend(corner=rrb.components.Corner2D.RightTop), **kw)


def _ranged(span: EventSpan) -> dict:
    """The x axis of a view shown over the event, and only its data in range."""
    lo, hi = rrb.TimeRangeBoundary.absolute(seconds=span.t_from_s), rrb.TimeRangeBoundary.absolute(seconds=span.t_to_s)
    return {"axis_x": rrb.TimeAxis(view_range=rrb.TimeRange(start=lo, end=hi)),
            "time_ranges": rrb.VisibleTimeRange(TIMELINE, start=lo, end=hi)}


def _event_views(span: EventSpan) -> rrb.Vertical:
    root = event_root(span.index)
    return rrb.Vertical(
        _series(name=f"event {span.index}: ring speed after lock, measured vs model [rad/s]", origin="/",
                contents=[f"{root}/ring_speed_radps/**"], **_ranged(span)),
        rrb.Horizontal(
            _series(name=f"event {span.index}: growth rate sigma [1/s], measured vs model", origin="/",
                    contents=[f"{root}/sigma_per_s/**"], **_ranged(span),
                    axis_y=rrb.ScalarAxis(range=span.sigma_range_per_s) if span.sigma_range_per_s else None),
            rrb.Spatial2DView(name=f"event {span.index}: sigma [1/s] against drum speed [m/s]",
                              origin=f"{root}/sigma_vs_speed"),
        ),
        row_shares=[3, 2],
        name=f"event {span.index}",
    )


def build_blueprint(spans: list[EventSpan]) -> rrb.Blueprint:
    if spans:
        events = [_event_views(s) for s in spans]
        top = events[0] if len(events) == 1 else rrb.Tabs(*events)
    else:
        top = _series(name="Ring speed [rad/s] (no braking event)", origin=f"{SIGNALS}/ring_speed_radps")
    signals = rrb.Horizontal(
        _series(name="Drum speed [m/s]", origin=f"{SIGNALS}/dyno_speed_mps"),
        _series(name="Wheel and ring speed [rad/s]", origin="/",
                contents=[f"{SIGNALS}/wheel_speed_radps", f"{SIGNALS}/ring_speed_radps"]),
        _series(name="Normal load [N]", origin=f"{SIGNALS}/normal_load_n"),
        _series(name="Brake torque [N m]", origin=f"{SIGNALS}/brake_torque_nm"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(top, signals, row_shares=[5, 2]),
            rrb.Vertical(rrb.TextDocumentView(name="Summary", origin=SUMMARY),
                         rrb.TextLogView(name="Events", origin=EVENTS), row_shares=[2, 1]),
            column_shares=[3, 1],
        ),
        rrb.TimePanel(timeline=TIMELINE, play_state="paused", state="collapsed"),
        collapse_panels=True,
    )


def event_spans(analysis) -> list[EventSpan]:
    end = analysis.recording.duration_s
    out = []
    for e in analysis.events:
        ev = e.event
        stop = ev.t_stop_s if ev.t_stop_s is not None else end
        out.append(EventSpan(ev.index, max(0.0, ev.t_lock_s - 0.1), min(end, stop + 0.1),
                             sigma_range(e.model.sigma_per_s, e.growth.sigma_per_s)))
    return out


def sigma_range(*series, margin: float = 0.15) -> tuple[float, float] | None:
    """The growth-rate view's y range: over the model's and the measured sigma (not their 2-se
    band, which early in a live replay reaches -10 and would squash the curves), sigma = 0 inside."""
    import numpy as np

    vals = np.concatenate([np.asarray(x, float).ravel() for x in series])
    vals = vals[np.isfinite(vals)]
    if not vals.size:
        return None
    lo, hi = min(float(vals.min()), 0.0), max(float(vals.max()), 0.0)
    pad = margin * max(hi - lo, 0.5)
    return (lo - pad, hi + pad)


def for_analysis(analysis) -> rrb.Blueprint:
    """The layout for one analyzed recording."""
    return build_blueprint(event_spans(analysis))
