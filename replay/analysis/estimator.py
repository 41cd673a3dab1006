"""The estimate of one event's growth rate and v* from the measured ring speed, in three steps
(``amplitude`` -> ``growth_fit`` -> ``vstar``); the live replay calls the same function on the
data so far (``t_to_s``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .amplitude import local_amplitude
from .growth_fit import GrowthFit, fit_growth, growth_series
from .mode_model import ModeModel
from .oscillation import EMPTY_GROWTH, AmplitudeSeries, GrowthSeries, OscillationOptions, VStar
from .vstar import v_star


@dataclass(frozen=True)
class Estimate:
    amplitude: AmplitudeSeries
    fit: GrowthFit | None
    growth: GrowthSeries
    v_star: VStar


def estimate(t_s: np.ndarray, ring_radps: np.ndarray, v_t_s: np.ndarray, v_mps: np.ndarray, mm: ModeModel,
             opt: OscillationOptions, *, t_to_s: float | None = None, log_ends_mid_event: bool = False) -> Estimate:
    a = local_amplitude(t_s, ring_radps, v_t_s, v_mps, mm, opt, t_to_s=t_to_s)
    fit = fit_growth(a, v_t_s, v_mps, opt, mm=mm) if a.t_s.size else None
    g = growth_series(a, fit, opt) if fit is not None else EMPTY_GROWTH
    return Estimate(a, fit, g, v_star(a, fit, opt, log_ends_mid_event=log_ends_mid_event or t_to_s is not None))
