"""The data behind the sigma-against-speed picture of one event (the bifurcation picture): the
model's sigma(v) at the event's load, the sigma(v) fitted to the measured amplitude with its
2-se band over the speeds the fit used, and both v* with the measured one's interval. Output
code draws it (``rerun_out.plot2d``); nothing is computed there."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SigmaOfSpeed:
    """The sigma-against-speed picture of one event (``picture``): the model's sigma(v), the fitted
    sigma(v) with its se over the speeds the fit used, both v* and the measured one's status."""
    v_mps: np.ndarray  # the model's curve
    sigma_model_per_s: np.ndarray
    v_fit_mps: np.ndarray  # the fitted curve (empty without a fit)
    sigma_fit_per_s: np.ndarray
    sigma_fit_se_per_s: np.ndarray
    v_star_model_mps: float | None
    v_star_measured_mps: float | None
    v_star_measured_ci_mps: tuple[float, float] | None
    status: str
    v_max_mps: float


def picture(v_max_mps: float, modes, estimate, v_star_model_mps: float | None, v_star) -> SigmaOfSpeed:
    """sigma(v) of the model (``modes``: a ``ModeModel``) up to ``v_max_mps``, the estimator's fit
    over the speeds it used (``estimate``: an ``estimator.Estimate``), both v* (``v_star``: a VStar)."""
    v = np.linspace(0.3, v_max_mps, 200)
    fit, a = estimate.fit, estimate.amplitude
    if fit is not None and a.v_mps[fit.mask].size:
        used = a.v_mps[fit.mask]
        vf = np.linspace(float(used.min()), float(used.max()), 150)
        sf, se = fit.sigma(vf)
    else:
        vf = sf = se = np.zeros(0)
    return SigmaOfSpeed(v, modes.sigma(v), vf, sf, se, v_star_model_mps, v_star.v_star_mps, v_star.ci_mps,
                        v_star.status, v_max_mps)


def sigma_of_speed(ea) -> SigmaOfSpeed:
    """``ea``: an ``analyze.EventAnalysis``."""
    v_max = float(max(ea.event.v_brake_mps or 0.0, ea.event.v_lock_mps)) + 0.5
    return picture(v_max, ea.modes, ea.estimate, ea.model.v_star_mps, ea.v_star_measured)


@dataclass(frozen=True)
class Residual:
    """Measured minus model ring speed over the model's run (what a comparison of two runs shows
    first), with its RMS over the span the summary's ratio uses."""
    t_s: np.ndarray
    residual_radps: np.ndarray  # NaN where the model's solver stopped
    rms_radps: float | None  # RMS(measured - model) over the first ``span_s`` of the run
    rms_ratio: float | None  # that over RMS(measured): ``EventAnalysis.model_rms_error_ratio``
    span_s: float


def ring_residual(ea, frame, *, span_s: float = 1.0) -> Residual:
    """``ea``: an ``analyze.EventAnalysis``; ``frame``: its recording's aligned frame."""
    m = ea.model
    t = frame["t_s"].to_numpy()[ea.event.i_rest:ea.event.i_end]
    ring = frame["ring_speed_radps"].to_numpy()[ea.event.i_rest:ea.event.i_end].astype(float)
    if t.size != m.t_s.size or not np.allclose(t, m.t_s):
        ring = np.interp(m.t_s, t, ring, left=np.nan, right=np.nan) if t.size else np.full(m.t_s.size, np.nan)
    r = ring - np.asarray(m.ring_speed_radps, float)
    first = (m.t_s - m.t_s[0] <= span_s) & np.isfinite(r) if m.t_s.size else np.zeros(0, bool)
    rms = float(np.sqrt(np.mean(r[first] ** 2))) if first.sum() >= 10 else None
    return Residual(np.asarray(m.t_s, float), r, rms, ea.model_rms_error_ratio, span_s)


@dataclass(frozen=True)
class TimeMark:
    """One instant a time plot marks (``event_marks``): its kind, log time and label."""
    kind: str  # "brake", "lock", "rest" or "stop"
    t_s: float  # log time
    label: str


def event_marks(ev) -> tuple[TimeMark, ...]:
    """The instants of one ``events.BrakingEvent`` that every time plot marks."""
    out = []
    if ev.t_brake_s is not None:
        out.append(TimeMark("brake", float(ev.t_brake_s), f"event {ev.index}: brake applied"))
    out.append(TimeMark("lock", float(ev.t_lock_s), f"event {ev.index}: wheel locked"))
    if ev.t_rest_s > ev.t_lock_s:
        out.append(TimeMark("rest", float(ev.t_rest_s), f"event {ev.index}: hub at rest"))
    if ev.t_stop_s is not None:
        out.append(TimeMark("stop", float(ev.t_stop_s), f"event {ev.index}: drum stopped"))
    return tuple(out)


def value_span(*series, margin: float = 0.08) -> tuple[float, float] | None:
    """The finite values' range with ``margin`` of it on each side (a marker line spans it, and a
    plot ranged to it never clips its trace); None when there is none."""
    vals = [np.asarray(s, float).ravel() for s in series]
    vals = np.concatenate(vals) if vals else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    if not vals.size:
        return None
    lo, hi = float(vals.min()), float(vals.max())
    pad = margin * (hi - lo) if hi > lo else max(abs(hi), 1.0) * margin
    return (lo - pad, hi + pad)


def difference(measured, fitted) -> np.ndarray:
    """measured - fitted, sample by sample (NaN where either is): a fit's residual to draw."""
    return np.asarray(measured, float) - np.asarray(fitted, float)
