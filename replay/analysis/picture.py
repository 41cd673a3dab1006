"""The data behind the sigma-against-speed picture of one event (the bifurcation picture): the
model's sigma(v) at the event's load, the sigma(v) fitted to the measured amplitude with its
2-se band over the speeds the fit used, and both v* with the measured one's interval. Output
code draws it (``rerun_out.plot2d``); nothing is computed there."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SigmaOfSpeed:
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


def sigma_of_speed(ea) -> SigmaOfSpeed:
    """``ea``: an ``analyze.EventAnalysis``."""
    v_max = float(max(ea.event.v_brake_mps or 0.0, ea.event.v_lock_mps)) + 0.5
    v = np.linspace(0.3, v_max, 200)
    fit, a = ea.estimate.fit, ea.estimate.amplitude
    if fit is not None:
        used = a.v_mps[fit.mask]
        vf = np.linspace(float(used.min()), float(used.max()), 150)
        sf, se = fit.sigma(vf)
    else:
        vf = sf = se = np.zeros(0)
    vs = ea.v_star_measured
    return SigmaOfSpeed(v, ea.modes.sigma(v), vf, sf, se, ea.model.v_star_mps, vs.v_star_mps, vs.ci_mps, vs.status, v_max)
