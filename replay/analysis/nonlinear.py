"""The growth of large oscillations, from the nonlinear model itself.

The linear estimate (growth_fit.py) fits ln A = c + ∫σ(v) dt to the measured amplitude: right
while the oscillation is small next to the slip speed. When the ring's swing R·A is a good part
of the drum speed (``max_slip_ratio``), the amplitude no longer grows at the linear σ(v): the
|ω_r| term and the friction curve's curvature act on it, up to stick-slip. There the model
itself is the estimator: the model alongside (the same state at lock, the same measured drive)
is run again with C_T scaled by a factor c, its ring speed put through the very windows the
measurement went through (``amplitude.amplitude_at``), and c is fitted so that the predicted
log-amplitude follows the measured one over the whole event. C_T stands for everything that
sets the oscillation's net damping (the friction's slope included): one free parameter, a σ
offset in effect. v* is the fitted model's Hopf speed at the event's load; its interval from the
curvature of the fit's cost (the windows' overlap counted) by finite differences of v*(c).

Assumptions: the tire file's other parameters (stiffness, friction curve, bristles) are
right up to what a change of damping absorbs; the state at lock is lock_state's.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...models import Rig, Tire, crossings
from .amplitude import amplitude_at
from .mode_model import ModeModel
from .model_alongside import ModelRun, rerun
from .oscillation import AmplitudeSeries, EstimatorOptions


@dataclass(frozen=True)
class NonlinearFit:
    """The C_T factor fitted to a large oscillation (``fit_nonlinear``) with its se, the measured and
    the fitted model's ln A at the windows, and the fitted model's v*: the model's value, never
    a measurement."""
    ct_factor: float  # on the tire file's C_T
    ct_factor_se: float
    ct_nms_per_rad: float
    t_s: np.ndarray  # the windows fitted
    v_mps: np.ndarray
    ln_amplitude_measured: np.ndarray
    ln_amplitude_model: np.ndarray  # the fitted model's, on the same windows
    chi2_red: float
    v_star_mps: float | None  # the fitted model's Hopf speed (None: stable at every speed)
    v_star_sd_mps: float | None  # statistical, from the factor's se


def large_share(a: AmplitudeSeries, radius_m: float, opt: EstimatorOptions) -> float:
    """The share of the observable windows (v >= v_min, A >= snr_observable se) whose swing R·A
    exceeds max_slip_ratio x the drum speed."""
    obs = (a.v_mps >= opt.v_min_mps) & (a.amplitude_radps >= opt.snr_observable * a.amplitude_se_radps)
    if not obs.any():
        return 0.0
    big = radius_m * a.amplitude_radps > opt.max_slip_ratio * np.maximum(a.v_mps, 1e-6)
    return float(np.mean(big[obs]))


def fit_nonlinear(tire: Tire, rig: Rig, run: ModelRun, t_s: np.ndarray, a: AmplitudeSeries, mm: ModeModel,
                  opt: EstimatorOptions) -> NonlinearFit | None:
    """The C_T factor that makes the model alongside's amplitude follow the measured one (module
    doc). ``t_s``: the estimate's time base (the windows of ``a`` lie on it). None when fewer than
    five windows stand out of the noise or the model cannot be run."""
    from scipy import optimize
    if run.y0 is None or run.drive is None:
        return None
    sel = (a.v_mps >= opt.v_min_mps) & (a.amplitude_radps >= opt.snr_observable * a.amplitude_se_radps)
    if sel.sum() < 5:
        return None
    sub = a.subset(sel)
    y = np.log(sub.amplitude_radps)
    sd = np.sqrt((sub.amplitude_se_radps / sub.amplitude_radps) ** 2 + opt.nonlinear_misfit ** 2)
    ct0 = tire.ct_nms_per_rad
    memo: dict[float, np.ndarray] = {}

    def predicted(ln_c: float) -> np.ndarray:
        key = round(float(ln_c), 6)
        if key not in memo:
            ring = rerun(dataclasses.replace(tire, ct_nms_per_rad=ct0 * float(np.exp(ln_c))), rig, run)
            ok = np.isfinite(ring)
            if ok.sum() < 20:
                memo[key] = np.full(sub.t_s.size, np.nan)
            else:
                on_t = np.interp(t_s, run.t_s[ok], ring[ok], right=np.nan)
                memo[key] = amplitude_at(t_s, on_t, sub, mm, opt)
        return memo[key]

    def cost(ln_c: float) -> float:
        amp = predicted(ln_c)
        r = (y - np.log(np.maximum(amp, 1e-12))) / sd
        return float(np.sum(np.where(np.isfinite(r), r, 30.0) ** 2))

    bound = np.log(opt.nonlinear_ct_range)
    res = optimize.minimize_scalar(cost, bounds=(-bound, bound), method="bounded", options={"xatol": 2e-3})
    x = float(res.x)
    if abs(x) > 0.98 * bound:  # on the bound: no damping in range explains the growth
        return None
    h = 0.02
    c0, cp, cm = cost(x), cost(x + h), cost(x - h)
    curv = (cp - 2 * c0 + cm) / h ** 2
    chi2_red = c0 / max(1, y.size - 1)
    # overlapping windows: about 1/step_fraction times fewer independent ones
    var = 2.0 / curv * max(1.0, chi2_red) / min(1.0, opt.step_fraction) if curv > 0 else np.inf
    se = float(np.sqrt(var))
    fitted = dataclasses.replace(tire, ct_nms_per_rad=ct0 * float(np.exp(x)))
    vs = _v_star(fitted, rig, run)
    vs_sd = None
    if vs is not None and np.isfinite(se):
        lo = _v_star(dataclasses.replace(tire, ct_nms_per_rad=ct0 * float(np.exp(x - se))), rig, run)
        hi = _v_star(dataclasses.replace(tire, ct_nms_per_rad=ct0 * float(np.exp(x + se))), rig, run)
        spread = [abs(z - vs) for z in (lo, hi) if z is not None]
        vs_sd = float(max(spread)) if spread else None
    return NonlinearFit(float(np.exp(x)), float(np.exp(x) * se), fitted.ct_nms_per_rad, sub.t_s, sub.v_mps, y,
                        np.log(np.maximum(predicted(x), 1e-12)), float(chi2_red), vs, vs_sd)


def _v_star(tire: Tire, rig: Rig, run: ModelRun) -> float | None:
    return crossings(tire, rig, model=run.model, normal_load_n=run.normal_load_n).v_star_mps
