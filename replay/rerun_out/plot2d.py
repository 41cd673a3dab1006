"""sigma against drum speed drawn as 2-D geometry in its own view: it needs no timeline (the
time panel can stay on log time). The plot is static: axes with ticks in m/s and 1/s, sigma = 0,
the model's sigma(v), the fitted sigma(v) with its 2-se band, and the two v* as large markers
with the measured one's 95 % interval as a bar. The drawing is y-down: y = -sigma x scale."""
from __future__ import annotations

import numpy as np
import rerun as rr

from .layout import MEASURED, MODEL, ZERO

PX_PER_MPS = 60.0
PX_PER_PER_S = 12.0
SIGMA_RANGE_PER_S = (-6.0, 8.0)


def _xy(v, s) -> np.ndarray:
    s = np.clip(np.asarray(s, float), *SIGMA_RANGE_PER_S)
    return np.c_[np.asarray(v, float) * PX_PER_MPS, -s * PX_PER_PER_S]


def _axes(stream, root: str, v_max: float) -> None:
    lo, hi = SIGMA_RANGE_PER_S
    x1 = v_max * PX_PER_MPS
    frame = [[[0, -hi * PX_PER_PER_S], [0, -lo * PX_PER_PER_S]], [[0, -lo * PX_PER_PER_S], [x1, -lo * PX_PER_PER_S]]]
    rr.log(f"{root}/axes", rr.LineStrips2D(frame, colors=[(160, 160, 160)], radii=[0.8]), static=True, recording=stream)
    rr.log(f"{root}/zero", rr.LineStrips2D([[[0, 0], [x1, 0]]], colors=[ZERO], radii=[0.6]), static=True,
           recording=stream)
    vt = np.arange(0, np.floor(v_max) + 1, 2 if v_max > 8 else 1)
    st = np.arange(np.ceil(lo / 4) * 4, hi + 1e-9, 4)
    ticks = [[x * PX_PER_MPS, -lo * PX_PER_PER_S + 12] for x in vt] + [[-22, -s * PX_PER_PER_S] for s in st]
    labels = [f"{x:g} m/s" for x in vt] + [f"{s:+g}/s" for s in st]
    rr.log(f"{root}/ticks", rr.Points2D(ticks, labels=labels, radii=[0.5], colors=[(160, 160, 160)], show_labels=True),
           static=True, recording=stream)
    rr.log(f"{root}/axis_label", rr.Points2D([[x1 / 2, -lo * PX_PER_PER_S + 30]], labels=["drum speed v [m/s]"],
                                             radii=[0.1], show_labels=True), static=True, recording=stream)


def send_sigma_of_speed(stream, root: str, p) -> None:
    """``p``: an ``analysis.picture.SigmaOfSpeed``."""
    _axes(stream, root, p.v_max_mps)
    rr.log(f"{root}/model", rr.LineStrips2D([_xy(p.v_mps, p.sigma_model_per_s)], colors=[MODEL], radii=[1.2]),
           static=True, recording=stream)
    top = -SIGMA_RANGE_PER_S[1] * PX_PER_PER_S
    x1 = p.v_max_mps * PX_PER_MPS
    rr.log(f"{root}/legend", rr.Points2D([[0.62 * x1, top + 10], [0.62 * x1, top + 30]], colors=[MODEL, MEASURED],
                                         radii=[4.0], labels=["sigma(v) of the model", "sigma(v) measured, +-2 se"],
                                         show_labels=True), static=True, recording=stream)
    if p.v_fit_mps.size:
        band = [_xy(p.v_fit_mps, p.sigma_fit_per_s + k * 2 * p.sigma_fit_se_per_s) for k in (1, -1)]
        rr.log(f"{root}/measured_band", rr.LineStrips2D(band, colors=[(158, 202, 225)], radii=[0.6]), static=True,
               recording=stream)
        rr.log(f"{root}/measured", rr.LineStrips2D([_xy(p.v_fit_mps, p.sigma_fit_per_s)], colors=[MEASURED],
                                                   radii=[1.6]), static=True, recording=stream)
    marks, colors, notes = [], [], []
    # the markers on sigma = 0; their words above (model) and below (measured) the axis
    for v, color, text, dy in ((p.v_star_model_mps, MODEL, "v* model", -2.5), (p.v_star_measured_mps, MEASURED,
                                                                                 "v* measured", 2.5)):
        if v is not None:
            marks.append(_xy([v], [0.0])[0])
            colors.append(color)
            notes.append((_xy([v], [dy])[0], f"{text} {v:.2f} m/s", color))
    if marks:
        rr.log(f"{root}/v_star", rr.Points2D(marks, colors=colors, radii=[7.0]), static=True, recording=stream)
        rr.log(f"{root}/v_star_label", rr.Points2D([n[0] for n in notes], labels=[n[1] for n in notes],
                                                   colors=[n[2] for n in notes], radii=[0.1], show_labels=True),
               static=True, recording=stream)
    if p.v_star_measured_ci_mps is not None:
        lo, hi = p.v_star_measured_ci_mps
        rr.log(f"{root}/v_star_interval", rr.LineStrips2D([_xy([lo, hi], [0.0, 0.0])], colors=[MEASURED], radii=[3.0]),
               static=True, recording=stream)
    else:
        rr.log(f"{root}/status", rr.Points2D([[p.v_max_mps * PX_PER_MPS / 2, -SIGMA_RANGE_PER_S[1] * PX_PER_PER_S]],
                                             labels=[f"v* measured: {p.status}"], radii=[0.1], show_labels=True),
               static=True, recording=stream)


# Figure 4 (v* against K_T, K_T on a log axis) as 2-D geometry: no timeline to switch either
PX_PER_DECADE = 300.0
PX_PER_MPS_V = 25.0


def _kt_xy(kt, v) -> np.ndarray:
    return np.c_[np.log10(np.asarray(kt, float)) * PX_PER_DECADE, -np.asarray(v, float) * PX_PER_MPS_V]


def send_figure4(stream, root: str, curves, points, colors) -> None:
    """``curves``: tire -> (K_T grid, model v*); ``points``: tire -> (K_T effective, measured v*);
    ``colors``: tire -> RGB. NaN (no v*) is drawn as nothing."""
    kt_lo, kt_hi, v_hi = 2000.0, 80000.0, 12.0
    x0, x1 = np.log10(kt_lo) * PX_PER_DECADE, np.log10(kt_hi) * PX_PER_DECADE
    rr.log(f"{root}/axes", rr.LineStrips2D([[[x0, -v_hi * PX_PER_MPS_V], [x0, 0], [x1, 0]]], colors=[(160, 160, 160)],
                                           radii=[0.8]), static=True, recording=stream)
    kt_ticks = [2000, 5000, 10000, 20000, 50000]
    v_ticks = np.arange(0, v_hi + 1e-9, 2)
    pos = [[np.log10(k) * PX_PER_DECADE, 14] for k in kt_ticks] + [[x0 - 30, -v * PX_PER_MPS_V] for v in v_ticks]
    labels = [f"{k / 1000:g}k" for k in kt_ticks] + [f"{v:g} m/s" for v in v_ticks]
    rr.log(f"{root}/ticks", rr.Points2D(pos, labels=labels, radii=[0.5], colors=[(160, 160, 160)], show_labels=True),
           static=True, recording=stream)
    rr.log(f"{root}/axis_label", rr.Points2D([[(x0 + x1) / 2, 40]], labels=["sidewall stiffness K_T [N m/rad]"],
                                             radii=[0.1], show_labels=True), static=True, recording=stream)
    for i, (tire, (kt, v)) in enumerate(sorted(curves.items())):
        color = colors[tire]
        ok = np.isfinite(v) & (np.asarray(kt) >= kt_lo) & (np.asarray(kt) <= kt_hi)
        runs = np.split(np.flatnonzero(ok), np.flatnonzero(np.diff(np.flatnonzero(ok)) > 1) + 1)
        strips = [_kt_xy(np.asarray(kt)[r], np.minimum(np.asarray(v)[r], v_hi)) for r in runs if r.size > 1]
        if strips:
            rr.log(f"{root}/{tire}/model", rr.LineStrips2D(strips, colors=[color], radii=[1.2]), static=True,
                   recording=stream)
        rr.log(f"{root}/{tire}/legend", rr.Points2D([[x1 - 260, -v_hi * PX_PER_MPS_V + 18 * i]], colors=[color],
                                                    radii=[4.0], labels=[f"{tire}: model v*(K_T), measured v*"],
                                                    show_labels=True), static=True, recording=stream)
        kt_m, v_m = points.get(tire, (np.zeros(0), np.zeros(0)))
        if len(kt_m):
            rr.log(f"{root}/{tire}/measured", rr.Points2D(_kt_xy(kt_m, v_m), colors=[color], radii=[6.0]),
                   static=True, recording=stream)
