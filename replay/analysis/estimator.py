"""The estimate of one event's growth rate and v* from the measured ring speed, in three steps
(``amplitude`` -> ``growth_fit`` -> ``vstar``); the live replay calls the same function on the
data so far (``t_to_s``)."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .amplitude import local_amplitude
from .growth_fit import GrowthFit, fit_growth, growth_series
from .mode_model import ModeModel
from .nonlinear import NonlinearFit, large_share
from .oscillation import EMPTY_GROWTH, AmplitudeSeries, GrowthSeries, EstimatorOptions, VStar
from .vstar import v_star, v_star_nonlinear

# (amplitude series) -> the nonlinear model fitted to it, with its sigma(v) on the windows' speeds
NonlinearRefit = Callable[[AmplitudeSeries], tuple[NonlinearFit, GrowthSeries] | None]


@dataclass(frozen=True)
class Estimate:
    amplitude: AmplitudeSeries
    fit: GrowthFit | None
    growth: GrowthSeries
    v_star: VStar
    nonlinear: NonlinearFit | None = None  # when the oscillation was too large for the linear growth rate


def estimate(t_s: np.ndarray, ring_radps: np.ndarray, v_t_s: np.ndarray, v_mps: np.ndarray, mm: ModeModel,
             opt: EstimatorOptions, *, t_to_s: float | None = None, log_ends_mid_event: bool = False,
             nonlinear: NonlinearRefit | None = None) -> Estimate:
    """The linear estimate; where the oscillation is too large for it (``large_share`` of the
    observable windows beyond ``max_slip_ratio``) or it finds nothing in a mode that stands
    ``clear_anr`` out of the noise, the nonlinear model's (``nonlinear``, when given)."""
    a = local_amplitude(t_s, ring_radps, v_t_s, v_mps, mm, opt, t_to_s=t_to_s)
    fit = fit_growth(a, v_t_s, v_mps, opt, mm=mm) if a.t_s.size else None
    g = growth_series(a, fit, opt) if fit is not None else EMPTY_GROWTH
    ends_early = log_ends_mid_event or t_to_s is not None
    linear = Estimate(a, fit, g, v_star(a, fit, opt, log_ends_mid_event=ends_early))
    if nonlinear is None or not _too_large_for_linear(linear, mm, opt):
        return linear
    refit = nonlinear(a)
    if refit is None:
        vs = linear.v_star
        return Estimate(a, fit, g, VStar(None, None, f"the oscillation is too large for the linear growth rate "
                                                     f"({100 * large_share(a, mm.radius_m, opt):.0f} % of the windows "
                                                     f"beyond R A = {opt.max_slip_ratio:g} v) and the nonlinear model "
                                                     f"could not be fitted to it (linear: {vs.reason})", "nonlinear",
                                         amplitude_to_noise=_anr(a)))
    nl, growth = refit
    return Estimate(a, fit, growth, v_star_nonlinear(nl, opt, log_ends_mid_event=ends_early), nl)


def _anr(a: AmplitudeSeries) -> float:
    ok = a.amplitude_se_radps > 0
    return float(np.max(a.amplitude_radps[ok] / a.amplitude_se_radps[ok])) if ok.any() else 0.0


def _too_large_for_linear(e: Estimate, mm: ModeModel, opt: EstimatorOptions) -> bool:
    if not e.amplitude.t_s.size:
        return False
    if large_share(e.amplitude, mm.radius_m, opt) >= opt.large_share:
        return True
    anr = e.v_star.amplitude_to_noise  # where the linear estimate lost the mode
    return e.v_star.status == "not_observable" and anr is not None and anr >= opt.clear_anr
