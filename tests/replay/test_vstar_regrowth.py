"""v* is measured only where the data show the regrowth below the turn (``vstar._regrows``): a fitted
sigma(v) that only bends up over the last window or two (a polynomial's freedom at the data's end)
is an upper bound, not a v*. A live estimate on a growing data end no longer says v*, below, v* ...
as the data go on down in speed."""
from __future__ import annotations

import numpy as np

from rigreplay.replay.analysis.growth_fit import Basis, GrowthFit
from rigreplay.replay.analysis.oscillation import AmplitudeSeries, EstimatorOptions
from rigreplay.replay.analysis.vstar import SIGNIFICANT_SE, v_star

OPT = EstimatorOptions()


def _case(v_lo_mps: float, coef_se: float):
    """A decelerating event's windows from 9 m/s down to ``v_lo_mps``; sigma(v) = -2 u - 1 in
    u = (ln v - mu) / scale (zero at u = -0.5), each coefficient's standard error ``coef_se``."""
    v = np.linspace(9.0, v_lo_mps, 40)
    t = np.linspace(0.0, 2.0, v.size)
    mu, scale = float(np.log(7.0)), 0.3
    basis = Basis("a polynomial of degree 1 in ln v", 1, mu, scale)
    coef = np.array([0.0, -1.0, -2.0])
    cov = np.diag([1e-6, coef_se ** 2, coef_se ** 2])
    amp = np.full(v.size, 0.5)
    a = AmplitudeSeries(t, v, amp, np.full(v.size, 0.005), np.full(v.size, 15.0), np.ones(v.size, bool))
    fit = GrowthFit(coef, cov, basis, np.log(amp), 1.0, np.ones(v.size, bool), np.zeros(v.size))
    return a, fit, float(np.exp(mu - 0.5 * scale))


def test_a_turn_with_the_regrowth_seen_below_it_is_measured():
    a, fit, turn = _case(4.5, 0.02)
    vs = v_star(a, fit, OPT, log_ends_mid_event=True)
    assert vs.status == "measured" and abs(vs.v_star_mps - turn) < 1e-3


def test_a_turn_whose_regrowth_is_not_significant_is_an_upper_bound():
    a, fit, turn = _case(5.75, 0.5)  # the data end just below the turn (5.93 m/s), the fit loose there
    s, se = fit.sigma(a.v_mps[a.v_mps < turn])
    assert (s > 0).any() and not (s - SIGNIFICANT_SE * se > 0).any()
    vs = v_star(a, fit, OPT, log_ends_mid_event=True)
    assert vs.status == "below" and vs.v_star_mps is None
    assert vs.bound_mps >= turn and "not significant" in vs.reason


def test_the_same_turn_is_measured_once_the_data_reach_far_enough_below_it():
    statuses = [str(v_star(*_case(v_lo, 0.5)[:2], OPT, log_ends_mid_event=True).status)
                for v_lo in np.linspace(6.5, 3.0, 15)]
    first = statuses.index("measured")
    assert first > 0 and all(s == "measured" for s in statuses[first:])  # once measured, it stays so
