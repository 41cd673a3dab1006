"""The batch's comparison .rrd: per-tire v* (measured with its interval, model) side by side,
and measured v* against K_T over the model's v*(K_T) curve for each tire on its rig — the
paper's Figure 4 with the data on it.

Timelines: ``event_index`` (the summary table's row order) and ``kt_nm_per_rad`` (sidewall
stiffness, integer N m/rad). A tire with a stiffness table is placed at its tangent stiffness
at the locked equilibrium at v* (``kt_effective_nm_per_rad``); its curve is the linear-K_T
tire with all other parameters equal.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

PALETTE = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (140, 86, 75)]


def write_comparison(frame, curves, path: Path, *, report: str) -> None:
    """The comparison recording of a batch's summary table, its tires' v*(K_T) curves
    (``batch_figures.KtCurve``) and its Markdown report, to ``path``."""
    import polars as pl

    from .rrd_file import rrd_file
    from .send import style
    from .sinks import APPLICATION_ID

    ok = frame.with_row_index("row").filter(pl.col("v_star_model_mps").is_not_null() | pl.col("v0_mps").is_not_null())
    tires = sorted(ok["tire"].drop_nulls().unique().to_list())
    by_tire = {c.tire: c for c in curves}
    views_events, views_kt = [], []
    with rrd_file(path, rr.RecordingStream(APPLICATION_ID, recording_id="rigreplay-batch-comparison")) as stream:
        for i, tire in enumerate(tires):
            color = PALETTE[i % len(PALETTE)]
            t = ok.filter(pl.col("tire") == tire)
            idx = [rr.TimeColumn("event_index", sequence=t["row"].to_numpy().astype(np.int64))]
            root = f"/tires/{tire}"
            light = tuple(min(255, c + 110) for c in color)
            for name, label, c in (("v_star_measured_mps", "v* measured", color),
                                   ("v_star_measured_ci_low_mps", "v* measured, 95 % low", (170, 170, 170)),
                                   ("v_star_measured_ci_high_mps", "v* measured, 95 % high", (170, 170, 170)),
                                   ("v_star_model_mps", "v* model", light)):
                style(stream, f"{root}/{name}", f"{tire}: {label} [m/s]", c, points=True, marker_size=4.0)
                vals = t[name].cast(pl.Float64).fill_null(np.nan).to_numpy()
                rr.send_columns(f"{root}/{name}", indexes=idx, columns=rr.Scalars.columns(scalars=vals), recording=stream)
            views_events.append(f"{root}/**")
            # Figure 4: the model's v*(K_T) for this tire on its rig, and the measured points
            curve = by_tire.get(tire)
            if curve is not None:
                fig = f"/figure4/{tire}"
                has = np.isfinite(curve.v_star_mps)  # no v* is drawn as nothing, not as 0
                style(stream, f"{fig}/v_star_model_mps", f"{tire}: model v*(K_T) [m/s]", color)
                rr.send_columns(f"{fig}/v_star_model_mps",
                                indexes=[rr.TimeColumn("kt_nm_per_rad",
                                                       sequence=np.round(curve.kt_nm_per_rad[has]).astype(np.int64))],
                                columns=rr.Scalars.columns(scalars=curve.v_star_mps[has]), recording=stream)
                meas = t.filter(pl.col("v_star_measured_mps").is_not_null() & pl.col("kt_effective_nm_per_rad").is_not_null())
                if meas.height:
                    style(stream, f"{fig}/v_star_measured_mps", f"{tire}: measured v* [m/s]", color, points=True,
                          marker_size=5.0)
                    rr.send_columns(f"{fig}/v_star_measured_mps",
                                    indexes=[rr.TimeColumn("kt_nm_per_rad",
                                                           sequence=np.round(meas["kt_effective_nm_per_rad"].to_numpy()).astype(np.int64))],
                                    columns=rr.Scalars.columns(scalars=meas["v_star_measured_mps"].to_numpy()), recording=stream)
                views_kt.append(f"{fig}/**")

        # Figure 4 again as 2-D geometry, readable without switching the time panel's timeline
        from .plot2d import send_figure4

        colors = {tire: PALETTE[i % len(PALETTE)] for i, tire in enumerate(tires)}
        measured = ok.filter(pl.col("v_star_measured_mps").is_not_null() & pl.col("kt_effective_nm_per_rad").is_not_null())
        points = {tire: (measured.filter(pl.col("tire") == tire)["kt_effective_nm_per_rad"].to_numpy(),
                         measured.filter(pl.col("tire") == tire)["v_star_measured_mps"].to_numpy()) for tire in tires}
        send_figure4(stream, "/figure4_plot", {c.tire: (c.kt_nm_per_rad, c.v_star_mps) for c in curves if c.tire in colors},
                     points, colors)
        rr.log("/report", rr.TextDocument(report, media_type=rr.MediaType.MARKDOWN), static=True,
               recording=stream)
        bp = rrb.Blueprint(
            rrb.Horizontal(
                rrb.Tabs(
                    rrb.Spatial2DView(name="Figure 4: v* [m/s] against K_T [N m/rad], model curves and measured points",
                                      origin="/figure4_plot"),
                    rrb.TimeSeriesView(name="v* per event [m/s] (timeline event_index)", origin="/",
                                       contents=views_events or ["/nothing"]),
                    rrb.TimeSeriesView(name="v* [m/s] against K_T [N m/rad] (timeline kt_nm_per_rad): Figure 4",
                                       origin="/", contents=views_kt or ["/nothing"]),
                ),
                rrb.TextDocumentView(name="Report", origin="/report"),
                column_shares=[3, 2],
            ),
            rrb.TimePanel(timeline="event_index", play_state="paused", state="collapsed"),
            collapse_panels=True,
        )
        rr.send_blueprint(bp, recording=stream)
