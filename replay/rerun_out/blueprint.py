"""The default layout: the ring speed after each lock (measured vs model, band, envelope) above
the growth rates; drum speed, wheel and ring speed, load and brake below (one unit per plot);
a second tab for sigma against drum speed; the summary and the event log on the right."""
from __future__ import annotations

import rerun.blueprint as rrb

from .layout import EVENTS, SIGNALS, SPEED_TIMELINE, SUMMARY, TIMELINE, event_root


def _series(**kw) -> rrb.TimeSeriesView:
    """A time-series view with its legend in the top-right corner, out of the data's way."""
    return rrb.TimeSeriesView(plot_legend=rrb.PlotLegend(corner=rrb.components.Corner2D.RightTop), **kw)


def _everything(timeline: str) -> rrb.VisibleTimeRange:
    """The whole timeline, wherever the time cursor is (a speed index is not played like time)."""
    return rrb.VisibleTimeRange(timeline, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite())


def build_blueprint(n_events: int, *, max_speed_mps: float = 12.0) -> rrb.Blueprint:
    ring_contents = [f"{event_root(i)}/ring_speed_radps/**" for i in range(n_events)] or [f"{SIGNALS}/ring_speed_radps"]
    sigma_contents = [f"{event_root(i)}/sigma_per_s/**" for i in range(n_events)] or ["/nothing"]
    bif_contents = [f"{event_root(i)}/bifurcation/**" for i in range(n_events)] or ["/nothing"]
    speed_views = [rrb.Spatial2DView(name=f"event {i}: sigma [1/s] against drum speed [m/s]",
                                     origin=f"{event_root(i)}/sigma_vs_speed") for i in range(n_events)]
    time_tab = rrb.Vertical(
        _series(name="Ring speed after lock: measured vs model [rad/s]", origin="/", contents=ring_contents),
        rrb.Horizontal(
            _series(name="Growth rate sigma [1/s]: measured vs model", origin="/", contents=sigma_contents),
            *(speed_views[:1] if len(speed_views) == 1 else [rrb.Tabs(*speed_views)] if speed_views else []),
            column_shares=[1, 1] if speed_views else None,
        ),
        rrb.Horizontal(
            _series(name="Drum speed [m/s]", origin=f"{SIGNALS}/dyno_speed_mps"),
            _series(name="Wheel and ring speed [rad/s]", origin="/",
                               contents=[f"{SIGNALS}/wheel_speed_radps", f"{SIGNALS}/ring_speed_radps"]),
            _series(name="Normal load [N]", origin=f"{SIGNALS}/normal_load_n"),
            _series(name="Brake torque [N m]", origin=f"{SIGNALS}/brake_torque_nm"),
        ),
        row_shares=[3, 2, 2],
        name="against log time",
    )
    speed_tab = rrb.Vertical(
        _series(name="sigma [1/s] against drum speed [mm/s] (select the drum_speed_mm_per_s timeline)",
                           origin="/", contents=bif_contents, time_ranges=_everything(SPEED_TIMELINE),
                           axis_x=rrb.TimeAxis(view_range=rrb.TimeRange(
                               start=rrb.TimeRangeBoundary.absolute(seq=0),
                               end=rrb.TimeRangeBoundary.absolute(seq=int(1000 * max_speed_mps))))),
        name="against drum speed",
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Tabs(time_tab, speed_tab),
            rrb.Vertical(rrb.TextDocumentView(name="Summary", origin=SUMMARY),
                         rrb.TextLogView(name="Events", origin=EVENTS), row_shares=[2, 1]),
            column_shares=[3, 1],
        ),
        rrb.TimePanel(timeline=TIMELINE, play_state="paused", state="collapsed"),
        collapse_panels=True,
    )


def for_analysis(analysis) -> rrb.Blueprint:
    """The layout for one analysed recording (the speed axis spans its fastest event)."""
    speeds = [e.event.v_brake_mps or e.event.v_lock_mps for e in analysis.events]
    return build_blueprint(len(analysis.events), max_speed_mps=(max(speeds) if speeds else 11.5) + 0.5)
