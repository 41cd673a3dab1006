"""The batch comparison's overlays: every test of the batch in one view each, coloured by tire,
aligned at the hub at rest (``batch_traces``).

- ring speed and sigma over time: time series on their own timeline, ``time_since_rest_s``
  (the log's own time would put each test elsewhere); each series named
  ``tire · file · event`` (the viewer's legend; hover shows it);
- sigma over drum speed: 2-D geometry with the event pictures' axes (``plot2d``), the measured
  windows as points joined by a line, the model's sigma(v) at the same speeds thin, a legend of
  the tires below;
- v* per test: 2-D geometry, one row per event, labelled by file: measured v* with its 95 %
  interval as a capped bar, a bound as an arrow from it, the model's v* as a ring.
"""
from __future__ import annotations

import numpy as np
import rerun as rr

from ..analysis.result import Status
from .plot2d import AXIS, PX_PER_MPS, PX_PER_PER_S, SIGMA_RANGE_PER_S, _axes, _labels, _log, _xy

OVERLAY = "/overlay"
TIMELINE_FROM_REST = "time_since_rest_s"
ROW_PX = 40.0  # v* per test: one row per event
ROW_PX_PER_MPS = 60.0
NAME_X = 200.0  # the names' column: its centre this far right of the axis' end (scene units)


def _series(stream, path: str, t, y, name: str, color, *, points: bool) -> None:
    """One series on the overlays' timeline: its style (send.style), then its samples in one column."""
    from .send import style

    t, y = np.asarray(t, float), np.asarray(y, float)
    style(stream, path, name, color, points=points, width=1.2, marker_size=2.5)
    if t.size:
        rr.send_columns(path, indexes=[rr.TimeColumn(TIMELINE_FROM_REST, duration=t)],
                        columns=rr.Scalars.columns(scalars=y), recording=stream)


def send_time_overlays(stream, traces, colors: dict) -> None:
    """``traces``: ``batch_traces.EventTrace``; ``colors``: tire -> RGB."""
    for k, tr in enumerate(traces):
        color = colors.get(tr.tire, AXIS)
        _series(stream, f"{OVERLAY}/ring_speed_radps/test_{k}", tr.t_ring_from_rest_s, tr.ring_speed_radps,
                tr.label, color, points=False)
        _series(stream, f"{OVERLAY}/sigma_per_s/test_{k}", tr.t_sigma_from_rest_s, tr.sigma_measured_per_s,
                tr.label, color, points=True)
    if traces:
        ends = [float(tr.t_ring_from_rest_s[-1]) for tr in traces if tr.t_ring_from_rest_s.size]
        _series(stream, f"{OVERLAY}/sigma_per_s/zero", [0.0, max(ends, default=1.0)], [0.0, 0.0], "sigma = 0",
                (128, 128, 128), points=False)


def sigma_v_top_mps(traces) -> float:
    """The end of the sigma(v) overlay's speed axis (m/s): the highest window speed + 0.5, rounded up."""
    vs = [float(np.nanmax(tr.v_sigma_mps)) for tr in traces if np.isfinite(tr.v_sigma_mps).any()]
    return float(np.ceil(max(vs, default=5.0) + 0.5))


def sigma_v_bounds(traces) -> tuple[tuple[float, float], tuple[float, float]]:
    """The sigma(v) overlay's visual bounds ((x from, to), (y from, to)) in scene units, the legend's
    rows below included."""
    lo, hi = SIGMA_RANGE_PER_S
    rows = len({tr.tire for tr in traces}) + 1
    return (-60.0, sigma_v_top_mps(traces) * PX_PER_MPS + 60.0), (-hi * PX_PER_PER_S - 24.0,
                                                                  -lo * PX_PER_PER_S + 40.0 + 16.0 * rows)


def send_sigma_v_overlay(stream, root: str, traces, colors: dict) -> None:
    """sigma(v) of every test: measured windows (points on a line), the model's at the same speeds (thin)."""
    v_max = sigma_v_top_mps(traces)
    _axes(stream, root, v_max)
    for k, tr in enumerate(traces):
        fin = np.isfinite(tr.v_sigma_mps) & np.isfinite(tr.sigma_measured_per_s)
        if fin.sum() < 1:
            continue
        color = colors.get(tr.tire, AXIS)
        order = np.argsort(tr.v_sigma_mps[fin])
        xy = _xy(tr.v_sigma_mps[fin][order], tr.sigma_measured_per_s[fin][order])
        _log(stream, f"{root}/test_{k}/measured", rr.Points2D(xy, colors=[color], radii=[-2.0],
                                                              labels=[tr.label] * len(xy), show_labels=False))
        _log(stream, f"{root}/test_{k}/measured_line", rr.LineStrips2D([xy], colors=[color], radii=[-0.8]))
        fm = fin & np.isfinite(tr.sigma_model_per_s)
        if fm.sum() > 1:
            o = np.argsort(tr.v_sigma_mps[fm])
            _log(stream, f"{root}/test_{k}/model", rr.LineStrips2D(
                [_xy(tr.v_sigma_mps[fm][o], tr.sigma_model_per_s[fm][o])], colors=[(*color, 120)], radii=[-2.5]))
    tires = sorted({tr.tire for tr in traces})
    y0 = -SIGMA_RANGE_PER_S[0] * PX_PER_PER_S + 44.0
    legend = [(t, colors.get(t, AXIS)) for t in tires]
    legend.append(("dots: measured sigma per window; wide pale line: the model's", AXIS))
    _labels(stream, f"{root}/legend", [[v_max * PX_PER_MPS / 2, y0 + 16.0 * i] for i in range(len(legend))],
            [x[0] for x in legend], [x[1] for x in legend])


def v_star_rows(frame) -> list:
    """The table's rows (``batch_table.Row``) with an event, sorted by tire, file and event: one row
    each of v* per test."""
    import polars as pl

    from ..batch_table import rows_of

    return rows_of(frame.filter(pl.col("event").is_not_null()).sort(["tire", "file", "event"]))


def v_star_top_mps(rows) -> float:
    """The end of the v*-per-test speed axis (m/s): the highest v*, interval or bound + 0.5, up to
    an even number."""
    vals = [x for r in rows for x in (r.v_star_measured_mps, r.v_star_measured_ci_high_mps,
                                      r.v_star_measured_bound_mps, r.v_star_model_mps)
            if x is not None and np.isfinite(x)]
    return float(2 * np.ceil((max(vals, default=4.0) + 0.5) / 2))


NAME_UNITS_PER_CHAR = 8.0  # a name's half-width per character, in scene units where the view fits a dozen rows


def row_name(r) -> str:
    """A row of v* per test as its name says it: ``<log name> #<event> (<tire>)``."""
    return f"{str(r.file).rsplit('/', 1)[-1]} #{r.event} ({r.tire})"


def v_star_bounds(rows) -> tuple[tuple[float, float], tuple[float, float]]:
    """The v*-per-test view's visual bounds ((x from, to), (y from, to)) in scene units, names
    included: a name is drawn centred on its point, at the UI's text size, so the longest one sets
    how far right the view reaches (its half-width estimated per character: at 1600x1000 the
    names of the sample logs' batch were cut by a few characters with a fixed margin)."""
    half = max([len(row_name(r)) * NAME_UNITS_PER_CHAR for r in rows], default=0.0)
    right = v_star_top_mps(rows) * ROW_PX_PER_MPS + NAME_X + max(NAME_X, half) + 20.0
    return (-40.0, right), (-10.0, ROW_PX * (len(rows) + 0.3) + 40.0)


def send_v_star_per_test(stream, root: str, frame, colors: dict) -> None:
    """One row per event, top to bottom, its name (file, event, tire) right of it: measured v*
    (dot, capped 95 % bar), a bound (arrow from it towards where v* is), the model's v* (a ring).
    Names keep their size while the view zooms: zoom in to part rows that crowd."""
    rows = v_star_rows(frame)
    v_hi = v_star_top_mps(rows)
    x1, y_end = v_hi * ROW_PX_PER_MPS, ROW_PX * (len(rows) + 0.3)
    _log(stream, f"{root}/axes", rr.LineStrips2D([[[0, 0], [0, y_end], [x1, y_end]]], colors=[AXIS], radii=[-1.0]))
    ticks = np.arange(0, v_hi + 1e-9, 1 if v_hi <= 8 else 2)
    _log(stream, f"{root}/grid", rr.LineStrips2D([[[v * ROW_PX_PER_MPS, 0], [v * ROW_PX_PER_MPS, y_end]]
                                                  for v in ticks[1:]], colors=[(70, 70, 70)], radii=[-0.5],
                                                 draw_order=5.0))
    _labels(stream, f"{root}/ticks", [[v * ROW_PX_PER_MPS, y_end + 16] for v in ticks],
            [f"{v:g}" + (" m/s" if v == ticks[-1] else "") for v in ticks])
    parts: dict[str, tuple[list, list]] = {k: ([], []) for k in ("name", "dot", "bar", "arrow", "model")}

    def add(kind, item, color):
        parts[kind][0].append(item)
        parts[kind][1].append(color)

    for i, r in enumerate(rows):
        y, color = ROW_PX * (i + 0.8), colors.get(r.tire, AXIS)
        # the name in a column right of the plot, on its row's line (a label is drawn just below its
        # point, in points: whatever the zoom, it stays on its row and off the data)
        add("name", [x1 + NAME_X, y - 0.3 * ROW_PX], row_name(r))
        v, lo, hi = r.v_star_measured_mps, r.v_star_measured_ci_low_mps, r.v_star_measured_ci_high_mps
        if v is not None:
            add("dot", [v * ROW_PX_PER_MPS, y], color)
        if lo is not None and hi is not None:
            a, b = lo * ROW_PX_PER_MPS, hi * ROW_PX_PER_MPS
            for seg in ([[a, y], [b, y]], [[a, y - 6], [a, y + 6]], [[b, y - 6], [b, y + 6]]):
                add("bar", seg, color)
        bound, status = r.v_star_measured_bound_mps, r.status
        if v is None and bound is not None:
            add("arrow", ([bound * ROW_PX_PER_MPS, y], [(1.0 if status == Status.ABOVE else -1.0) * 0.8 * ROW_PX_PER_MPS,
                                                          0.0]), color)
        if r.v_star_model_mps is not None:
            add("model", [r.v_star_model_mps * ROW_PX_PER_MPS, y], color)
    (names, texts), (dots, dcol), (bars, bcol), (arrows, acol), (model, mcol) = parts.values()
    if names:
        _log(stream, f"{root}/names", rr.Points2D(names, labels=texts, radii=[0.5], colors=[AXIS], show_labels=True))
    if model:  # a ring: the tire's colour with the background inside
        _log(stream, f"{root}/model", rr.Points2D(model, colors=mcol, radii=[-6.0], draw_order=10.0))
        _log(stream, f"{root}/model_inside", rr.Points2D(model, colors=[(18, 18, 18)], radii=[-3.5], draw_order=11.0))
    if bars:
        _log(stream, f"{root}/measured_interval", rr.LineStrips2D(bars, colors=bcol, radii=[-1.2], draw_order=12.0))
    if dots:
        _log(stream, f"{root}/measured", rr.Points2D(dots, colors=dcol, radii=[-4.0], draw_order=13.0))
    if arrows:
        _log(stream, f"{root}/bound", rr.Arrows2D(origins=[a[0] for a in arrows], vectors=[a[1] for a in arrows],
                                                  colors=acol, radii=[-1.5], draw_order=13.0))
