"""The fit's .rrd: each ``fit_output.FitCurve`` as a measured and a fitted series; a tab per braking
event (logs may share log times), one view per quantity, each ranged to what was fitted."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .layout import TIMELINE
from .rrd_file import rrd_file
from .send import scalars, style
from .sinks import APPLICATION_ID

VIEWS = {"drum_speed_mps": "drum speed: measured vs fitted friction [m/s]",
         "ring_speed_radps": "ring speed after lock: measured vs fitted model [rad/s]",
         "wheel_speed_radps": "hub speed after lock: measured vs fitted model [rad/s]",
         "ring_twist_rad": "sidewall twist after lock: measured vs fitted model [rad]"}


def _view(name: str, curve) -> rrb.TimeSeriesView:
    lo = rrb.TimeRangeBoundary.absolute(seconds=float(np.min(curve.t_s)))
    hi = rrb.TimeRangeBoundary.absolute(seconds=float(np.max(curve.t_s)))
    return rrb.TimeSeriesView(name=name, origin="/", contents=[f"{curve.entity}/**"],
                              plot_legend=rrb.PlotLegend(corner=rrb.components.Corner2D.RightTop),
                              axis_x=rrb.TimeAxis(view_range=rrb.TimeRange(start=lo, end=hi)),
                              time_ranges=rrb.VisibleTimeRange(TIMELINE, start=lo, end=hi))


def write_fit_rrd(curves, path: Path) -> None:
    events: dict[str, list] = {}
    for c in curves:
        events.setdefault(c.entity.rsplit("/", 1)[0], []).append(c)
    tabs = []
    for cs in events.values():
        title = cs[0].label.split(":", 1)[0]
        views = [_view(f"{title}: {VIEWS[c.quantity]}", c) for q in VIEWS for c in cs if c.quantity == q]
        tabs.append(rrb.Vertical(*views, name=title))
    bp = rrb.Blueprint(tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs),
                       rrb.TimePanel(state="collapsed", play_state="paused"), collapse_panels=True)
    with rrd_file(path, rr.RecordingStream(APPLICATION_ID, recording_id="rigreplay-fit"), blueprint=bp) as stream:
        for c in curves:
            for name, vals, color in (("measured", c.measured, (31, 119, 180)), ("fitted", c.fitted, (214, 39, 40))):
                style(stream, f"{c.entity}/{name}", f"{c.label} {name}", color)
                scalars(stream, c.recording, f"{c.entity}/{name}", c.t_s, vals)
