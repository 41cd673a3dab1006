"""The fit's .rrd: each ``fit_output.FitCurve`` as a measured and a fitted series with its residual
(measured - fitted) below, a tab per event and quantity (logs may share log times), each ranged
to what was fitted; beside them the fitted parameters (value, sd, 95 % interval, or why fixed).
The measured trace is a wide line and the fit a chain of small points over it (a plot draws its
points after its lines; lines in path order, which would put "measured" over "fitted")."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..analysis.picture import difference, value_span
from .layout import TIMELINE, ZERO
from .rrd_file import rrd_file
from .send import scalars, style
from .sinks import APPLICATION_ID

VIEWS = {"drum_speed_mps": ("drum", "drum speed [m/s]: measured blue, fit red dots"),
         "ring_speed_radps": ("ring", "ring speed [rad/s]: measured blue, fit red dots"),
         "wheel_speed_radps": ("hub", "hub speed [rad/s]: measured blue, fit red dots"),
         "ring_twist_rad": ("twist", "sidewall twist [rad]: measured blue, fit red dots")}
MEASURED_WIDE = (80, 160, 230)
FITTED = (214, 39, 40)
PARAMETERS = "/fit/parameters"


def _ranged(curve, **kw) -> dict:
    lo = rrb.TimeRangeBoundary.absolute(seconds=float(np.min(curve.t_s)))
    hi = rrb.TimeRangeBoundary.absolute(seconds=float(np.max(curve.t_s)))
    return dict(origin="/", plot_legend=rrb.PlotLegend(visible=False),
                axis_x=rrb.TimeAxis(view_range=rrb.TimeRange(start=lo, end=hi)),
                time_ranges=rrb.VisibleTimeRange(TIMELINE, start=lo, end=hi), **kw)


def _tab(title: str, curve) -> rrb.Vertical:
    short, name = VIEWS[curve.quantity]
    span = value_span(curve.measured, curve.fitted)
    fit = rrb.TimeSeriesView(name=name, contents=[f"{curve.entity}/measured", f"{curve.entity}/fitted"],
                             **_ranged(curve, axis_y=rrb.ScalarAxis(range=span) if span else None))
    res = rrb.TimeSeriesView(name="residual: measured − fitted", contents=[f"{curve.entity}/residual/**"],
                             **_ranged(curve))
    return rrb.Vertical(fit, res, row_shares=[2, 1], name=f"{title} {short}")


def _num(x: float | None) -> str:
    """Three significant figures, without an exponent."""
    if x is None or not np.isfinite(x):
        return "–"
    return f"{float(f'{x:.3g}'):.0f}" if abs(x) >= 1000 else f"{x:.3g}"


def parameters_markdown(result) -> str:
    """A ``fit.FitResult``'s parameters as a Markdown table (three significant figures)."""
    if result is None:
        return "# Fitted parameters\n\nSee the `.fit.json` written beside the fitted tire file."
    lines = ["# Fitted parameters", "", "| parameter | value ± sd | 95 % |", "|---|---|---|"]
    for name, p in result.parameters.items():
        ci = p.ci95
        value = _num(p.value) + ("" if p.sd is None else f" ± {_num(p.sd)}")
        lines.append(f"| {name} | {value} | {p.state if ci is None else f'{_num(ci[0])} to {_num(ci[1])}'} |")
    lines += [""] + [f"- {name}: {p.state}, {p.reason}" for name, p in result.parameters.items() if p.reason]
    if result.kt_at_lock_nm_per_rad is not None:
        lines += ["", f"effective K_T at lock: {_num(result.kt_at_lock_nm_per_rad)} ± "
                      f"{_num(result.kt_at_lock_sd_nm_per_rad)} N m/rad"]
    lines += ["", f"drum speed residual RMS: {_num(result.drum_residual_rms_mps)} m/s", "",
              f"{len(result.events)} braking event(s)"]
    lines += [f"- skipped: {s}" for s in result.skipped]
    return "\n".join(lines)


def write_fit_rrd(curves, path: Path, *, result=None) -> None:
    """``curves``: ``fit_output.FitCurve``; ``result``: the ``fit.FitResult`` whose parameters the
    side panel lists (without it, the panel points to the .fit.json)."""
    order = list(VIEWS)
    tabs = [_tab(c.label.split(":", 1)[0], c) for c in sorted(curves, key=lambda c: (c.entity.rsplit("/", 1)[0],
                                                                                       order.index(c.quantity)))]
    bp = rrb.Blueprint(rrb.Horizontal(tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs),
                                      rrb.TextDocumentView(name="fitted parameters", origin=PARAMETERS),
                                      column_shares=[3, 2]),
                       rrb.TimePanel(state="collapsed", play_state="paused"), collapse_panels=True)
    with rrd_file(path, rr.RecordingStream(APPLICATION_ID, recording_id="rigreplay-fit"), blueprint=bp) as stream:
        rr.log(PARAMETERS, rr.TextDocument(parameters_markdown(result), media_type=rr.MediaType.MARKDOWN), static=True,
               recording=stream)
        for c in curves:
            style(stream, f"{c.entity}/fitted", f"{c.label} fitted", FITTED, points=True, marker_size=1.3)
            scalars(stream, c.recording, f"{c.entity}/fitted", c.t_s, c.fitted)
            style(stream, f"{c.entity}/measured", f"{c.label} measured", MEASURED_WIDE, width=5.0)
            scalars(stream, c.recording, f"{c.entity}/measured", c.t_s, c.measured)
            style(stream, f"{c.entity}/residual/value", f"{c.label} measured - fitted", (31, 119, 180), width=1.2)
            scalars(stream, c.recording, f"{c.entity}/residual/value", c.t_s, difference(c.measured, c.fitted))
            style(stream, f"{c.entity}/residual/zero", "0", ZERO, width=0.8)
            scalars(stream, c.recording, f"{c.entity}/residual/zero", [c.t_s[0], c.t_s[-1]], [0.0, 0.0])
