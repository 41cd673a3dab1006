"""The estimate of one event's growth rate and v* from the measured ring speed, in three steps
(``amplitude`` -> ``growth_fit`` -> ``vstar``); the live replay calls the same function on the
data so far (``t_to_s``)."""
from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .amplitude import local_amplitude
from .growth_fit import GrowthFit, fit_growth, growth_series
from .mode_model import ModeModel
from .nonlinear import NonlinearFit, large_share
from .oscillation import EMPTY_GROWTH, AmplitudeSeries, GrowthSeries, EstimatorOptions, VStar
from .passage_correction import corrected
from .result import Status
from .vstar import v_star

# (amplitude series) -> the nonlinear model fitted to it, with its sigma(v) on the windows' speeds
NonlinearRefit = Callable[[AmplitudeSeries], tuple[NonlinearFit, GrowthSeries] | None]


@dataclass(frozen=True)
class Estimate:
    """One event's estimate: the windows' amplitude, the fit of ln A (None: no fit), sigma(v) at
    the windows and v*; with the nonlinear model's fit when the oscillation was too large for the
    linear one (the model's value, never the measured v*)."""
    amplitude: AmplitudeSeries
    fit: GrowthFit | None
    growth: GrowthSeries
    v_star: VStar
    nonlinear: NonlinearFit | None = None  # when the oscillation was too large for the linear growth rate
    fit_t_s: np.ndarray | None = None  # the drum speed the fit integrated (for a refit over other windows)
    fit_v_mps: np.ndarray | None = None


def estimate(t_s: np.ndarray, ring_radps: np.ndarray, v_t_s: np.ndarray, v_mps: np.ndarray, mm: ModeModel,
             opt: EstimatorOptions, *, t_to_s: float | None = None, log_ends_mid_event: bool = False,
             nonlinear: NonlinearRefit | None = None, hub_radps: np.ndarray | None = None) -> Estimate:
    """The linear estimate (with ``hub_radps`` on ``t_s``, the hub speed's evidence combined into the
    ring's amplitude where it carries the mode: ``_with_hub``); where the oscillation is too large for it
    (``large_share`` of the observable windows beyond ``max_slip_ratio``) or it finds nothing in a
    mode that stands ``clear_anr`` out of the noise, the nonlinear model's (``nonlinear``, when given)."""
    a = local_amplitude(t_s, ring_radps, v_t_s, v_mps, mm, opt, t_to_s=t_to_s)
    fit = fit_growth(a, v_t_s, v_mps, opt, mm=mm) if a.t_s.size else None
    ends_early = log_ends_mid_event or t_to_s is not None
    vs = v_star(a, fit, opt, log_ends_mid_event=ends_early)
    if hub_radps is not None and opt.joint_hub and fit is not None:
        a, fit, vs = _with_hub(t_s, ring_radps, hub_radps, a, fit, vs, v_t_s, v_mps, mm, opt, ends_early)
    vs = corrected(vs, fit, a, mm, opt)
    g = growth_series(a, fit, opt) if fit is not None else EMPTY_GROWTH
    linear = Estimate(a, fit, g, vs, fit_t_s=v_t_s, fit_v_mps=v_mps)
    if nonlinear is None or not _too_large_for_linear(linear, mm, opt):
        return linear
    return _large(linear, nonlinear(a), mm, opt, ends_early)


def _with_hub(t_s, ring_radps, hub_radps, a: AmplitudeSeries, fit: GrowthFit, vs: VStar, v_t_s, v_mps,
              mm: ModeModel, opt: EstimatorOptions, ends_early: bool) -> tuple[AmplitudeSeries, GrowthFit, VStar]:
    """The ring's amplitude, fit and v*, or those of the ring's amplitude with the hub's evidence
    combined in (``amplitude.with_hub``) where the hub carries the mode and the two agree: the same
    status and, measured, v* within 2 sd of their difference (bounded by var(ring) + var(both)),
    else the ring's."""
    from .amplitude import with_hub

    both = with_hub(t_s, ring_radps, hub_radps, a, mm, opt)
    joint = fit_growth(both, v_t_s, v_mps, opt, mm=mm) if both is not None else None
    if joint is None:
        return a, fit, vs
    vj = v_star(both, joint, opt, log_ends_mid_event=ends_early)
    if vj.status != vs.status:
        return a, fit, vs
    if vs.status == Status.MEASURED:
        def var(x: VStar) -> float:
            return max(((x.ci_mps[1] - x.ci_mps[0]) / (2 * 1.96)) ** 2 - opt.model_error_mps ** 2, 0.0)

        # (not Hausman's var(ring) - var(both): both variances carry the misfit floor the windows share,
        # which makes their difference too small a yardstick; the sum bounds the difference's variance)
        if abs(vj.v_star_mps - vs.v_star_mps) > 2.0 * np.sqrt(var(vs) + var(vj)):
            return a, fit, vs
    return both, joint, dataclasses.replace(vj, reason=f"{vj.reason}; the ring's amplitude with the hub speed's "
                                                       "evidence combined in (the same mode, weighted by their noise)",
                                            measured_from=("ring_speed_radps", "wheel_speed_radps"))


def _large(linear: Estimate, refit, mm: ModeModel, opt: EstimatorOptions, ends_early: bool) -> Estimate:
    """A large oscillation. Measured means measured: v* stays what the data say, the linear
    estimate over the windows still in the linear regime (those beyond R A = max_slip_ratio v are
    already out of its fit); where that says nothing (no fit, or the mode lost in the noise) the
    status is ``nonlinear``: not estimated from the data. The tire file's model refitted to the
    whole amplitude (C_T scaled, nonlinear.py) is reported beside it as the model's value
    (``Estimate.nonlinear``, the result's v_star_model_fitted_mps), never as measured."""
    a, vs = linear.amplitude, linear.v_star
    big = (f"{100 * large_share(a, mm.radius_m, opt):.0f} % of the windows have R A beyond "
           f"{opt.max_slip_ratio:g} x the drum speed")
    nl = None if refit is None else refit[0]
    fitted = ("the nonlinear model could not be fitted to it" if nl is None else
              f"the tire file's model refitted to it (C_T x {nl.ct_factor:.3f}) has v* "
              + ("none" if nl.v_star_mps is None else f"{nl.v_star_mps:.2f} m/s")
              + ": the model's value, not a measurement")
    if linear.fit is not None and vs.status == Status.BELOW and vs.bound_mps is not None:
        # the small windows end before v*: the larger ones after them may reach it (a v* they place
        # under the bound the small ones set is taken; the bound stands otherwise)
        wide = _extended(linear, mm, opt, ends_early)
        if wide is not None and wide.v_star.status == Status.MEASURED and wide.v_star.v_star_mps <= vs.bound_mps:
            return dataclasses.replace(wide, v_star=dataclasses.replace(
                wide.v_star, reason=f"{wide.v_star.reason}; the linear regime's windows alone: {vs.reason}; "
                                    f"{fitted}"), nonlinear=nl)
    if linear.fit is not None and vs.status != Status.NOT_OBSERVABLE:
        return dataclasses.replace(linear, v_star=dataclasses.replace(
            _amplitude_error(vs, opt),
            reason=f"{vs.reason}; a large oscillation ({big}: those windows left out of the fit, +- "
                   f"{100 * opt.large_amplitude_error:g} % of v* for the amplitude's effect); {fitted}"), nonlinear=nl)
    wide = _extended(linear, mm, opt, ends_early)
    if wide is not None:
        return dataclasses.replace(wide, v_star=dataclasses.replace(wide.v_star, reason=f"{wide.v_star.reason}; "
                                                                                         f"{fitted}"), nonlinear=nl)
    return dataclasses.replace(linear, v_star=VStar(None, None, f"the oscillation is too large for the linear growth "
                                                                f"rate ({big}), and the data say nothing else (linear: "
                                                                f"{vs.reason}); {fitted}", Status.NONLINEAR,
                                                    amplitude_to_noise=_anr(a)), nonlinear=nl)


def _extended(linear: Estimate, mm: ModeModel, opt: EstimatorOptions, ends_early: bool) -> Estimate | None:
    """Too few windows in the linear regime: the same fit over every window whose swing stays
    below the drum speed (R A <= ``large_slip_ratio`` v: no stick-slip). **Assumption**: what the oscillation's size does to the growth rate
    beyond max_slip_ratio costs v* up to ``large_amplitude_error`` of itself (measured on
    bench/indep_sim.py's large-amplitude cases: 0.5-3.6 %), added to its interval in quadrature."""
    a = linear.amplitude
    used = (a.v_mps >= opt.v_min_mps) & np.isfinite(a.v_mps) & (
        mm.radius_m * a.amplitude_radps <= opt.large_slip_ratio * np.maximum(a.v_mps, 1e-6))
    wide = dataclasses.replace(a, used=used)
    # (the describing-function term left out: over a single event's path, amplitude and speed both
    # change, and with windows this large the two trade off, measured on the same cases)
    fit = (fit_growth(wide, linear.fit_t_s, linear.fit_v_mps, dataclasses.replace(opt, amplitude_terms=False), mm=mm)
           if linear.fit_t_s is not None else None)
    if fit is None:
        return None
    vs = v_star(wide, fit, opt, log_ends_mid_event=ends_early)
    how = (f"(a large oscillation: windows up to R A = {opt.large_slip_ratio:g} x the drum speed, "
           f"+- {100 * opt.large_amplitude_error:g} % of v* for the amplitude's effect on the growth rate)")
    vs = _amplitude_error(vs, opt)
    return Estimate(wide, fit, growth_series(wide, fit, opt), dataclasses.replace(vs, reason=f"{vs.reason} {how}"),
                    fit_t_s=linear.fit_t_s, fit_v_mps=linear.fit_v_mps)


def _amplitude_error(vs: VStar, opt: EstimatorOptions) -> VStar:
    """A measured v* of a large oscillation, its interval widened by ``large_amplitude_error`` of v*
    (95 %, in quadrature)."""
    if vs.status != Status.MEASURED or vs.v_star_mps is None or vs.ci_mps is None:
        return vs
    half = max(vs.v_star_mps - vs.ci_mps[0], vs.ci_mps[1] - vs.v_star_mps)
    half = float(np.hypot(half, 1.96 * opt.large_amplitude_error * vs.v_star_mps))
    return dataclasses.replace(vs, ci_mps=(max(0.0, vs.v_star_mps - half), vs.v_star_mps + half))


def _anr(a: AmplitudeSeries) -> float:
    ok = a.amplitude_se_radps > 0
    return float(np.max(a.amplitude_radps[ok] / a.amplitude_se_radps[ok])) if ok.any() else 0.0


def _too_large_for_linear(e: Estimate, mm: ModeModel, opt: EstimatorOptions) -> bool:
    if not e.amplitude.t_s.size:
        return False
    if large_share(e.amplitude, mm.radius_m, opt) >= opt.large_share:
        return True
    anr = e.v_star.amplitude_to_noise  # where the linear estimate lost the mode
    return e.v_star.status == Status.NOT_OBSERVABLE and anr is not None and anr >= opt.clear_anr
