"""The batch's comparison .rrd: measured v* against K_T over the model's v*(K_T) curve for each
tire on its rig (the paper's Figure 4 with the data on it, as 2-D geometry: one curve per
distinct curve, the measured points with their 95 % intervals, the statuses that bound v* as
arrows), v* per test labelled by file, and the model's v* over K_T x K_ST once per distinct plane
with every tire's events marked (Figure 5) — the last two the same figures as the HTML report's.
No timeline to switch.

A tire with a stiffness table is placed at its tangent stiffness at the locked equilibrium at
v* (``kt_effective_nm_per_rad``); its curve is the linear-K_T tire with all other parameters
equal.
"""
from __future__ import annotations

from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

PALETTE = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (140, 86, 75)]


def write_comparison(frame, curves, path: Path, *, report: str, images=()) -> None:
    """The comparison recording of a batch's summary table, its tires' v*(K_T) curves
    (``batch_figures.KtCurve``), the batch's pictures (``report.html.Image``: v* per test, Figure 5
    per distinct plane — the report's own bytes) and its Markdown report, to ``path``: Figure 4 as
    2-D geometry (hover for values) beside v* per test (labelled by file), Figure 5 and the report
    in tabs."""
    import polars as pl

    from ..batch_figures import distinct_curves, figure4_points
    from .plot2d import figure4_bounds, send_figure4
    from .rrd_file import rrd_file
    from .sinks import APPLICATION_ID

    ok = frame.filter(pl.col("v_star_model_mps").is_not_null() | pl.col("v0_mps").is_not_null())
    tires = sorted(ok["tire"].drop_nulls().unique().to_list())
    colors = {tire: PALETTE[i % len(PALETTE)] for i, tire in enumerate(tires)}
    shown = distinct_curves([c for c in curves if c.tire in colors])
    points = [p for p in figure4_points(ok) if p.tire in colors]
    with rrd_file(path, rr.RecordingStream(APPLICATION_ID, recording_id="rigreplay-batch-comparison")) as stream:
        send_figure4(stream, "/figure4_plot", shown, points, colors)
        shown_images = {f"/{im.key}": im for im in images if im.key == "v_star_per_test" or im.key.startswith("figure5/")}
        for entity, im in shown_images.items():
            rr.log(entity, rr.EncodedImage(contents=im.png, media_type="image/png"), static=True, recording=stream)
        rr.log("/report", rr.TextDocument(report, media_type=rr.MediaType.MARKDOWN), static=True,
               recording=stream)
        (x0, x1), (y0, y1) = figure4_bounds(shown, points)
        fig4 = rrb.Spatial2DView(name="Figure 4: v* [m/s] against K_T [N m/rad]", origin="/figure4_plot",
                                 visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1]))
        views = {entity: rrb.Spatial2DView(name=im.title, origin=entity) for entity, im in shown_images.items()}
        per_test = [views["/v_star_per_test"]] if "/v_star_per_test" in views else []
        bp = rrb.Blueprint(
            rrb.Horizontal(
                rrb.Tabs(fig4, *(v for e, v in views.items() if e.startswith("/figure5/"))),
                rrb.Tabs(*per_test, rrb.TextDocumentView(name="Report", origin="/report")),
                column_shares=[1, 1],
            ),
            rrb.TimePanel(state="collapsed"),
            collapse_panels=True,
        )
        rr.send_blueprint(bp, recording=stream)
