"""sigma against drum speed drawn as 2-D geometry in its own view: it needs no timeline (the
time panel can stay on log time). The plot is static: axes with ticks in m/s and 1/s, sigma = 0,
the model's sigma(v), the fitted sigma(v) with its 2-se band (a translucent strip as wide as the
band, never thinner than the line), and each v* as a pin standing on sigma = 0 at v*: the
model's up to a head near the top, the measured one's down to a head near the bottom with its
95 % interval as a capped bar there; labels in rows of their own, clear of the curves (a
label keeps its size in points while the scene is scaled to the view). The drawing is y-down:
y = -sigma x scale."""
from __future__ import annotations

import numpy as np
import rerun as rr

from ..analysis.result import Status
from .layout import MEASURED, MODEL, ZERO

PX_PER_MPS = 40.0
PX_PER_PER_S = 12.0
SIGMA_RANGE_PER_S = (-4.0, 7.0)
AXIS = (160, 160, 160)
BAND = (158, 202, 225, 110)


def scene_bounds(v_max_mps: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """The picture's x and y range in scene units, with room for the labels at its edges (the
    view's visual bounds: the viewer's own fit zooms in over the first frames)."""
    lo, hi = SIGMA_RANGE_PER_S
    return (-60.0, v_max_mps * PX_PER_MPS + 60.0), (-hi * PX_PER_PER_S - 24.0, -lo * PX_PER_PER_S + 34.0)


def _xy(v, s) -> np.ndarray:
    s = np.clip(np.asarray(s, float), *SIGMA_RANGE_PER_S)
    return np.c_[np.asarray(v, float) * PX_PER_MPS, -s * PX_PER_PER_S]


def _log(stream, path: str, archetype) -> None:
    rr.log(path, archetype, static=True, recording=stream)


def _labels(stream, path: str, xy, labels, colors=(AXIS,)) -> None:
    _log(stream, path, rr.Points2D(xy, labels=labels, radii=[0.5], colors=list(colors), show_labels=True))


def _axes(stream, root: str, v_max: float) -> None:
    lo, hi = SIGMA_RANGE_PER_S
    x1, y_top, y_bottom = v_max * PX_PER_MPS, -hi * PX_PER_PER_S, -lo * PX_PER_PER_S
    _log(stream, f"{root}/axes", rr.LineStrips2D([[[0, y_top], [0, y_bottom], [x1, y_bottom]]], colors=[AXIS],
                                                 radii=[-1.0]))
    _log(stream, f"{root}/zero", rr.LineStrips2D([[[0, 0], [x1, 0]]], colors=[ZERO], radii=[-1.0]))
    vt = np.arange(0, np.floor(v_max) + 1e-9, 2 if v_max > 6 else 1)
    st = np.arange(np.ceil(lo / 4) * 4, hi + 1e-9, 4)
    # the units on the last tick of each axis: no axis label to collide with a tick
    _labels(stream, f"{root}/ticks",
            [[x * PX_PER_MPS, y_bottom + 18] for x in vt] + [[-26, -s * PX_PER_PER_S] for s in st],
            [f"{x:g}" + (" m/s" if x == vt[-1] else "") for x in vt]
            + [(f"{s:+g}" if s else "0") + ("/s" if s == st[-1] else "") for s in st])


def _band(stream, root: str, p) -> None:
    """The fit's +-2 se as a translucent strip: one segment per step, its radius the band's half-width
    (scene units), or 2.5 points where that is thinner (a band narrower than a line still shows)."""
    xy = _xy(p.v_fit_mps, p.sigma_fit_per_s)
    half = 2 * p.sigma_fit_se_per_s * PX_PER_PER_S
    half = 0.5 * (half[1:] + half[:-1])
    strips = np.stack([xy[:-1], xy[1:]], axis=1)  # (segments, 2, 2): rerun's numpy path, not one list per strip
    radii = np.where(half > 3.0, half, -2.5)
    _log(stream, f"{root}/measured_band", rr.LineStrips2D(strips, colors=[BAND], radii=radii))


def _pins(stream, root: str, p) -> None:
    """Each v* a pin on sigma = 0: the model's head above the axis, the measured one's below with its
    interval as a capped bar under the head; their labels in the plot's free corners (top right:
    sigma(v) decays at speed; bottom right: it never falls that low), each in its pin's colour."""
    lo_s, hi_s = SIGMA_RANGE_PER_S
    x1 = p.v_max_mps * PX_PER_MPS
    heads, colors, stems, labels = [], [], [], []
    for v, color, sigma_head, corner, text in (
            (p.v_star_model_mps, MODEL, 1.5, 0.85 * hi_s, "v* model"),
            (p.v_star_measured_mps, MEASURED, -0.9, 0.7 * lo_s, "v* measured")):
        if v is None:
            continue
        head = _xy([v], [sigma_head])[0]
        heads.append(head)
        colors.append(color)
        stems.append([[head[0], 0.0], head])
        labels.append(([0.72 * x1, _xy([0.0], [corner])[0][1]], f"{text} {v:.2f} m/s", color))
    if not heads:
        return
    _log(stream, f"{root}/v_star_stem", rr.LineStrips2D(stems, colors=colors, radii=[-1.0]))
    _log(stream, f"{root}/v_star", rr.Points2D(heads, colors=colors, radii=[-3.5]))
    _labels(stream, f"{root}/v_star_label", [x[0] for x in labels], [x[1] for x in labels], [x[2] for x in labels])
    if p.v_star_measured_ci_mps is not None and p.v_star_measured_mps is not None:
        lo, hi = p.v_star_measured_ci_mps
        y = _xy([0.0], [-0.9])[0][1] + 9
        x0, x1 = lo * PX_PER_MPS, hi * PX_PER_MPS
        bar = [[[x0, y], [x1, y]], [[x0, y - 5], [x0, y + 5]], [[x1, y - 5], [x1, y + 5]]]
        _log(stream, f"{root}/v_star_interval", rr.LineStrips2D(bar, colors=[MEASURED], radii=[-1.5]))


# the parts of a sigma(v) picture that one picture has and another may not: each is drawn or cleared,
# so a picture sent over an earlier one (a live session's estimates, then the final result) leaves
# none of the earlier one's behind
SIGMA_V_PARTS = {"measured_band": rr.LineStrips2D, "measured": rr.LineStrips2D, "v_star_stem": rr.LineStrips2D,
                 "v_star": rr.Points2D, "v_star_label": rr.Points2D, "v_star_interval": rr.LineStrips2D,
                 "status": rr.Points2D}


def send_sigma_of_speed(stream, root: str, p) -> None:
    """``p``: an ``analysis.picture.SigmaOfSpeed``. No legend in the scene: the view's title names
    the colours."""
    has_fit, has_v = bool(p.v_fit_mps.size), p.v_star_model_mps is not None or p.v_star_measured_mps is not None
    drawn = {"measured_band": has_fit, "measured": has_fit, "v_star_stem": has_v, "v_star": has_v,
             "v_star_label": has_v, "status": p.v_star_measured_mps is None,
             "v_star_interval": p.v_star_measured_ci_mps is not None and p.v_star_measured_mps is not None}
    for part, archetype in SIGMA_V_PARTS.items():  # what this picture does not draw: every field emptied
        if not drawn[part]:  # (only those: a static write and its overwrite in one batch can read back empty)
            _log(stream, f"{root}/{part}", archetype.cleared())
    _axes(stream, root, p.v_max_mps)
    _log(stream, f"{root}/model", rr.LineStrips2D([_xy(p.v_mps, p.sigma_model_per_s)], colors=[MODEL], radii=[-1.5]))
    if p.v_fit_mps.size:
        _band(stream, root, p)
        _log(stream, f"{root}/measured", rr.LineStrips2D([_xy(p.v_fit_mps, p.sigma_fit_per_s)], colors=[MEASURED],
                                                         radii=[-1.0]))
    _pins(stream, root, p)
    if p.v_star_measured_mps is None:
        where = [0.72 * p.v_max_mps * PX_PER_MPS, -0.8 * SIGMA_RANGE_PER_S[0] * PX_PER_PER_S]
        _labels(stream, f"{root}/status", [where], [f"v* measured: {p.status}"], [MEASURED])


# Figure 4 (v* against K_T, K_T on a log axis) as 2-D geometry: no timeline to switch either
PX_PER_DECADE = 300.0
PX_PER_MPS_V = 25.0
KT_RANGE_NM_PER_RAD = (2000.0, 80000.0)
LEGEND_ROW = 26.0  # scene units between the legend's rows (below the plot)


def _kt_xy(kt, v) -> np.ndarray:
    return np.c_[np.log10(np.asarray(kt, float)) * PX_PER_DECADE, -np.asarray(v, float) * PX_PER_MPS_V]


def figure4_top_mps(curves, points) -> float:
    """The v* axis' top: above every curve, interval and bound (nothing clamped), in 2 m/s steps."""
    vals = [np.asarray(c.v_star_mps, float) for c in curves]
    vals += [np.array([x for x in (p.v_star_mps, p.bound_mps, *(p.ci_mps or ())) if x is not None], float)
             for p in points]
    vals = np.concatenate(vals) if vals else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    return float(2 * np.ceil((vals.max() + 0.2) / 2)) if vals.size else 12.0


def figure4_bounds(curves, points) -> tuple[tuple[float, float], tuple[float, float]]:
    """The scene's x and y range with its labels: the view's visual bounds."""
    x0, x1 = (np.log10(k) * PX_PER_DECADE for k in KT_RANGE_NM_PER_RAD)
    rows = len(curves) + len({p.tire for p in points})
    return (x0 - 80.0, x1 + 30.0), (-figure4_top_mps(curves, points) * PX_PER_MPS_V - 30.0, 80.0 + LEGEND_ROW * rows)


def _figure4_axes(stream, root: str, v_hi: float) -> tuple[float, float]:
    x0, x1 = (np.log10(k) * PX_PER_DECADE for k in KT_RANGE_NM_PER_RAD)
    _log(stream, f"{root}/axes", rr.LineStrips2D([[[x0, -v_hi * PX_PER_MPS_V], [x0, 0], [x1, 0]]], colors=[AXIS],
                                                 radii=[-1.0]))
    kt_ticks = [2000, 5000, 10000, 20000, 50000]
    v_ticks = np.arange(0, v_hi + 1e-9, 2)
    _labels(stream, f"{root}/ticks", [[np.log10(k) * PX_PER_DECADE, 6] for k in kt_ticks]
            + [[x0 - 34, -v * PX_PER_MPS_V - 8] for v in v_ticks],
            [f"{k / 1000:g}k" for k in kt_ticks] + [f"{v:g} m/s" for v in v_ticks])
    _labels(stream, f"{root}/axis_label", [[(x0 + x1) / 2, 38]], ["sidewall stiffness K_T [N m/rad]"])
    return x0, x1


def _figure4_points(stream, root: str, tire: str, pts, color) -> None:
    """Measured v* as points with their 95 % intervals (capped bars); bounds as arrows from the bound."""
    meas = [p for p in pts if p.v_star_mps is not None]
    if meas:
        _log(stream, f"{root}/{tire}/measured", rr.Points2D(_kt_xy([p.kt_nm_per_rad for p in meas],
                                                                   [p.v_star_mps for p in meas]),
                                                            colors=[color], radii=[-3.0]))
        bars = []
        for p in (p for p in meas if p.ci_mps is not None):
            (x, lo), (_, hi) = _kt_xy([p.kt_nm_per_rad] * 2, list(p.ci_mps))
            bars += [[[x, lo], [x, hi]], [[x - 6, lo], [x + 6, lo]], [[x - 6, hi], [x + 6, hi]]]
        if bars:
            _log(stream, f"{root}/{tire}/measured_interval", rr.LineStrips2D(bars, colors=[color], radii=[-1.2]))
    bounds = [p for p in pts if p.v_star_mps is None]
    if bounds:
        up = [1.0 if p.status == Status.ABOVE else -1.0 for p in bounds]
        _log(stream, f"{root}/{tire}/bound", rr.Arrows2D(
            origins=_kt_xy([p.kt_nm_per_rad for p in bounds], [p.bound_mps for p in bounds]),
            vectors=[[0.0, -u * 1.2 * PX_PER_MPS_V] for u in up], colors=[color], radii=[-1.5]))


def send_figure4(stream, root: str, curves, points, colors) -> None:
    """``curves``: the distinct ``batch_figures.KtCurve`` (each drawn once, named by its tires);
    ``points``: ``batch_figures.Figure4Point``; ``colors``: tire -> RGB. NaN (no v*) is drawn as
    nothing; the v* axis reaches above everything drawn. The legend is rows below the plot."""
    from ..batch_figures import BOUND_STATUSES

    v_hi = figure4_top_mps(curves, points)
    x0, x1 = _figure4_axes(stream, root, v_hi)
    kt_lo, kt_hi = KT_RANGE_NM_PER_RAD
    legend: list[tuple[str, tuple]] = []
    for c in curves:
        kt, v = np.asarray(c.kt_nm_per_rad, float), np.asarray(c.v_star_mps, float)
        ok = np.isfinite(v) & (kt >= kt_lo) & (kt <= kt_hi)
        runs = np.split(np.flatnonzero(ok), np.flatnonzero(np.diff(np.flatnonzero(ok)) > 1) + 1)
        strips = [_kt_xy(kt[r], v[r]) for r in runs if r.size > 1]
        if strips:
            _log(stream, f"{root}/{c.tire}/model", rr.LineStrips2D(strips, colors=[colors[c.tire]], radii=[-1.5]))
        legend.append((f"line: model v*(K_T) of {', '.join(c.names)}", colors[c.tire]))
    for tire in sorted({p.tire for p in points}):
        pts = [p for p in points if p.tire == tire]
        _figure4_points(stream, root, tire, pts, colors[tire])
        kinds = ["measured v* (95 %)"] if any(p.v_star_mps is not None for p in pts) else []
        kinds += sorted({f"v* {BOUND_STATUSES[p.status]} bound ({p.status})" for p in pts if p.v_star_mps is None})
        legend.append((f"{tire}: {', '.join(kinds)}", colors[tire]))
    if legend:
        _labels(stream, f"{root}/legend", [[(x0 + x1) / 2, 66 + LEGEND_ROW * i] for i in range(len(legend))],
                [x[0] for x in legend], [x[1] for x in legend])
