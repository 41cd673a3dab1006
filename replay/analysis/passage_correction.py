"""v* measured, corrected for the test's passage through it (``EstimatorOptions.passage_correction``).

A test's oscillation stops decaying where sigma(v) of the *test* crosses zero: the drum decelerates
through the speeds (the rate term) and the oscillation arrives at v* with an amplitude A (the
amplitude term), both absent from the model's frozen-speed, zero-amplitude v* (docs/model.md) that
a tire is compared by (docs/estimation.md, "A test's v* and the model's"). At the measured v*, with
the fit's own slope dsigma/dv there:

- rate: Delta_rate = -v-dot x bracket(v*) / (dsigma/dv), the bracket from the model's growth mode
  (passage.rate_per_mps), v-dot the drum's deceleration over the windows around v*;
- amplitude: Delta_amp = -(sigma(v*, A) - sigma(v*, 0)) / (dsigma/dv), sigma(v*, A) from the
  tire file's nonlinear equations at a frozen drum speed with the oscillation's fitted amplitude A at
  v* (``PassageModel.amplitude_sigma_per_s``): not linear in A beyond ~1 rad/s (for the corpora's
  6-25 rad/s oscillations the linear gamma A of passage.py predicts -0.3 to -1.1 m/s, this term
  -0.19 to +0.33: bench/bench_allowance.py). Left out where the fit carries its own
  describing-function term (the data's zero-amplitude sigma is then reported).

v* corrected = v* - Delta_rate - Delta_amp. **Assumption** (a parameter, ``passage_structural``):
the amplitude term is the tire file's friction law's; another law (one without LuGre's |omega_r|
term, or with its own) may shift v* by as much, either way. So |Delta_amp| x ``passage_structural``
is added in quadrature to the interval's sd: an oscillation that reaches v* small has a narrow
interval, a large one an interval as wide as what its size may do. The reason says so.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .growth_fit import GrowthFit
from .mode_model import ModeModel
from .oscillation import AmplitudeSeries, EstimatorOptions, VStar
from .result import Method, Status
from .vstar import checked_interval

NEAR_WINDOWS = 6  # the windows nearest v* that give the amplitude there and the drum's deceleration


@dataclasses.dataclass(frozen=True)
class PassageShift:
    """What the test's passage moved v* by [m/s] (positive: the test's v* is above the frozen one)
    and what it rests on: the drum's deceleration [m/s^2] and the oscillation's amplitude [rad/s] at v*."""
    rate_mps: float
    amplitude_mps: float
    vdot_mps2: float
    amplitude_radps: float


def passage_shift(vs: VStar, fit: GrowthFit, a: AmplitudeSeries, mm: ModeModel) -> PassageShift | None:
    """The two shifts at a measured v* (None where they cannot be computed: no model, no falling
    sigma at v*, a failed frozen run)."""
    if mm.passage is None or vs.v_star_mps is None:
        return None
    r = float(vs.v_star_mps)
    s = fit.sigma(np.array([r - 1e-3, r + 1e-3]))[0]
    slope = float(s[1] - s[0]) / 2e-3
    if not slope < 0:
        return None
    v, t = a.v_mps[fit.mask], a.t_s[fit.mask]
    near = np.argsort(np.abs(v - r))[:NEAR_WINDOWS]
    if near.size < 3:
        return None
    vdot = float(np.polyfit(t[near], v[near], 1)[0])
    a_star = float(np.exp(fit.ln_amplitude[near[0]]))  # the fitted amplitude: the noise floor taken off
    rate = -vdot * mm.passage.rate_per_mps(r) / slope
    amp = 0.0
    if not fit.amplitude_powers:
        d = mm.passage.amplitude_sigma_per_s(r, a_star)
        if d is None:
            return None
        amp = -d / slope
    return PassageShift(float(rate), float(amp), vdot, a_star)


def corrected(vs: VStar, fit: GrowthFit | None, a: AmplitudeSeries, mm: ModeModel, opt: EstimatorOptions) -> VStar:
    """``vs`` with v* corrected for the test's passage and the amplitude term's share of the
    interval (module doc); unchanged unless measured by the linear growth rate with a fit."""
    if not opt.passage_correction or vs.status != Status.MEASURED or vs.method != Method.LINEAR or fit is None \
            or vs.ci_mps is None:
        return vs
    sh = passage_shift(vs, fit, a, mm)
    if sh is None:
        return vs
    r = float(vs.v_star_mps)
    sd = float(np.hypot((vs.ci_mps[1] - r) / 1.96, opt.passage_structural * sh.amplitude_mps))
    v = r - sh.rate_mps - sh.amplitude_mps
    span = float(np.ptp(a.v_mps[fit.mask]))
    amp_text = (f"the {sh.amplitude_radps:.2f} rad/s oscillation {-sh.amplitude_mps:+.3f} m/s, the tire file's friction "
                f"law's, within the interval as +/-{opt.passage_structural * abs(sh.amplitude_mps):.3f} m/s (another law "
                "may act otherwise)") if not fit.amplitude_powers else "the oscillation's size taken out by the fit itself"
    reason = (f"{vs.reason}; corrected for the test's passage through it, {r:.2f} -> {v:.2f} m/s: the drum's "
              f"{sh.vdot_mps2:.2f} m/s^2 {-sh.rate_mps:+.3f} m/s, {amp_text}")
    return checked_interval(dataclasses.replace(vs, v_star_mps=v, ci_mps=(v - 1.96 * sd, v + 1.96 * sd), reason=reason),
                            span)
