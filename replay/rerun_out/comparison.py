"""The batch's comparison .rrd:

- every test overlaid, coloured by tire: ring speed and sigma against the time since the hub
  came to rest (their own timeline, ``time_since_rest_s``), sigma against drum speed
  (``overlay.py``);
- v* per test, drawn natively (one row per event, labelled by file);
- measured v* against K_T over the model's v*(K_T) curve for each tire on its rig (the paper's
  Figure 4 with the data on it, as 2-D geometry: one curve per distinct curve, the measured
  points with their 95 % intervals, the statuses that bound v* as arrows);
- the model's v* over K_T x K_ST once per distinct plane with every tire's events marked
  (Figure 5, the HTML report's own picture), and the report.

A tire with a stiffness table is placed at its tangent stiffness at the locked equilibrium at
v* (``kt_effective_nm_per_rad``); its curve is the linear-K_T tire with all other parameters
equal.
"""
from __future__ import annotations

from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

LEGEND_MAX = 6  # tests overlaid with a legend
PALETTE = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (140, 86, 75)]
COLOR_NAMES = ("blue", "red", "green", "purple", "orange", "brown")  # PALETTE's, for the views' titles


def tire_legend(tires) -> str:
    """Which colour is which tire, in words (a view's title: the legend that always fits)."""
    return ", ".join(f"{t} {COLOR_NAMES[i % len(COLOR_NAMES)]}" for i, t in enumerate(tires))


def _overlay_range(traces) -> dict:
    """The overlays' x axis: from the earliest start to the end of the longest test."""
    from .overlay import TIMELINE_FROM_REST

    t0 = min((float(tr.t_ring_from_rest_s[0]) for tr in traces if tr.t_ring_from_rest_s.size), default=-1.0)
    t1 = max((float(tr.t_ring_from_rest_s[-1]) for tr in traces if tr.t_ring_from_rest_s.size), default=5.0)
    lo, hi = rrb.TimeRangeBoundary.absolute(seconds=t0), rrb.TimeRangeBoundary.absolute(seconds=t1)
    return {"axis_x": rrb.TimeAxis(view_range=rrb.TimeRange(start=lo, end=hi)),
            "time_ranges": rrb.VisibleTimeRange(TIMELINE_FROM_REST, start=lo, end=hi),
            # a legend while it fits beside the curves; with more tests, hover names each one
            "plot_legend": rrb.PlotLegend(corner="RightTop", visible=len(traces) <= LEGEND_MAX)}


def write_comparison(frame, curves, path: Path, *, report: str, images=(), traces=()) -> None:
    """The comparison recording of a batch's summary table, its tires' v*(K_T) curves
    (``batch_figures.KtCurve``), the batch's pictures (``report.html.Image``: Figure 5 per distinct
    plane — the report's own bytes), its Markdown report and every event's ``batch_traces.EventTrace``
    to ``path``: the tests overlaid (ring speed and sigma over the time since the hub came to rest,
    sigma over drum speed; ``overlay.py``) beside v* per test (labelled by file), Figure 4 as 2-D
    geometry (hover for values), Figure 5 and the report in tabs."""
    import polars as pl

    from ..batch_figures import distinct_curves, figure4_points
    from .overlay import (OVERLAY, TIMELINE_FROM_REST, send_sigma_v_overlay, send_time_overlays,
                          send_v_star_per_test, sigma_v_bounds, v_star_bounds, v_star_rows)
    from .plot2d import figure4_bounds, send_figure4
    from .rrd_file import rrd_file
    from .sinks import APPLICATION_ID

    ok = frame.filter(pl.col("v_star_model_mps").is_not_null() | pl.col("v0_mps").is_not_null())
    tires = sorted(set(ok["tire"].drop_nulls().unique().to_list()) | {tr.tire for tr in traces})
    colors = {tire: PALETTE[i % len(PALETTE)] for i, tire in enumerate(tires)}
    shown = distinct_curves([c for c in curves if c.tire in colors])
    points = [p for p in figure4_points(ok) if p.tire in colors]
    with rrd_file(path, rr.RecordingStream(APPLICATION_ID, recording_id="rigreplay-batch-comparison")) as stream:
        send_time_overlays(stream, traces, colors)
        send_sigma_v_overlay(stream, f"{OVERLAY}/sigma_vs_speed", traces, colors)
        send_v_star_per_test(stream, "/v_star_per_test", frame, colors)
        send_figure4(stream, "/figure4_plot", shown, points, colors)
        shown_images = {f"/{im.key}": im for im in images if im.key.startswith("figure5/")}
        for entity, im in shown_images.items():
            rr.log(entity, rr.EncodedImage(contents=im.png, media_type="image/png"), static=True, recording=stream)
        rr.log("/report", rr.TextDocument(report, media_type=rr.MediaType.MARKDOWN), static=True,
               recording=stream)
        (x0, x1), (y0, y1) = figure4_bounds(shown, points)
        fig4 = rrb.Spatial2DView(name="Figure 4: v* [m/s] against K_T [N m/rad]", origin="/figure4_plot",
                                 visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1]))
        figs5 = [rrb.Spatial2DView(name=im.title, origin=entity) for entity, im in shown_images.items()]
        (vx, vy), (sx, sy) = v_star_bounds(v_star_rows(frame)), sigma_v_bounds(traces)
        per_test = rrb.Spatial2DView(name="v* per test [m/s]: dot measured (95 % bar), ring model, arrow a bound", origin="/v_star_per_test",
                                     visual_bounds=rrb.VisualBounds2D(x_range=list(vx), y_range=list(vy)))
        sigma_v = rrb.Spatial2DView(name=f"σ [1/s] against drum speed [m/s]: {tire_legend(tires)}",
                                    origin=f"{OVERLAY}/sigma_vs_speed",
                                    visual_bounds=rrb.VisualBounds2D(x_range=list(sx), y_range=list(sy)))
        rng, legend = _overlay_range(traces), tire_legend(tires)
        overlays = rrb.Vertical(
            rrb.TimeSeriesView(name=f"ring speed [rad/s] from the hub at rest [s]: {legend}",
                               origin=f"{OVERLAY}/ring_speed_radps", **rng),
            rrb.TimeSeriesView(name=f"growth rate σ [1/s] from the hub at rest [s]: {legend}",
                               origin=f"{OVERLAY}/sigma_per_s", **rng),
        )
        bp = rrb.Blueprint(
            rrb.Horizontal(
                overlays,
                rrb.Tabs(per_test, sigma_v, fig4, *figs5, rrb.TextDocumentView(name="Report", origin="/report")),
                column_shares=[1, 1],
            ),
            rrb.TimePanel(timeline=TIMELINE_FROM_REST, play_state="paused", state="collapsed"),
            collapse_panels=True,
        )
        rr.send_blueprint(bp, recording=stream)
