"""Eigen-analysis against closed forms, and the |omega_r| linearisation against the nonlinear model."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.signal import find_peaks

from rigreplay.models import growth_rate, pack, quasi_static_margin
from rigreplay.models.simulate import locked_initial_state, simulate
from rigreplay.models.stability import frozen_jacobian


def sorted_eigs(x):
    x = np.asarray(x)
    return x[np.lexsort((x.imag, x.real))]


@pytest.mark.parametrize("v", [1.0, 8.0])
def test_unloaded_3_state_eigenvalues_closed_form(tire1, rigid_rig, v):
    # F_z -> 0 decouples the ring (a damped oscillator) from the bristle (first-order lag)
    p, tab = pack(tire1, rigid_rig, normal_load_n=1e-9)
    lam = np.linalg.eigvals(frozen_jacobian(v, p, tab))
    J, C, K = tire1.jr_kgm2, tire1.ct_nms_per_rad, tire1.kt_nm_per_rad
    g = tire1.mu_c + (tire1.mu_s - tire1.mu_c) * np.exp(-((v / tire1.vs_mps) ** tire1.alpha))
    ring = np.roots([J, C, K])
    bristle = -tire1.sigma0_per_m * v / g
    np.testing.assert_allclose(sorted_eigs(lam), sorted_eigs(np.r_[ring, bristle]), rtol=1e-9)


def test_unloaded_5_state_eigenvalues_closed_form(tire1, rig):
    # ring and hub as two coupled oscillators: det(M s^2 + C s + K) = 0, multiplied out by hand
    p, tab = pack(tire1, rig, normal_load_n=1e-9)
    lam = np.linalg.eigvals(frozen_jacobian(5.0, p, tab))
    Jr, Ct, Kt = tire1.jr_kgm2, tire1.ct_nms_per_rad, tire1.kt_nm_per_rad
    Jw, Cs, Ks = rig.jw_kgm2, rig.cst_nms_per_rad, rig.kst_nm_per_rad
    a = np.polymul([Jr, Ct, Kt], [Jw, Ct + Cs, Kt + Ks])
    b = np.polymul([Ct, Kt], [Ct, Kt])
    quartic = np.polysub(a, b)
    g = tire1.mu_c + (tire1.mu_s - tire1.mu_c) * np.exp(-((5.0 / tire1.vs_mps) ** tire1.alpha))
    ref = np.r_[np.roots(quartic), -tire1.sigma0_per_m * 5.0 / g]
    np.testing.assert_allclose(sorted_eigs(lam), sorted_eigs(ref), rtol=1e-8)


def envelope_rate(t, w):
    """Growth rate [1/s] of an oscillation from a straight-line fit to log |peaks|."""
    i, _ = find_peaks(np.abs(w))
    return np.polyfit(t[i], np.log(np.abs(w[i])), 1)[0]


@pytest.mark.parametrize("v", [2.0, 3.0, 7.0, 10.0])
def test_frozen_speed_nonlinear_growth_matches_re_lambda(tire2, rig, v):
    """Linearising |omega_r| with derivative 0: a tiny oscillation of the full nonlinear model
    grows (below v* = 4.7 m/s) or decays (above) at Re(lambda) within 5 %."""
    sigma = growth_rate(tire2, rig, [v]).sigma_per_s[0]
    y0 = locked_initial_state(tire2, rig, v0_mps=v, ring_speed_radps=1e-4)
    t = np.linspace(0, 3.0, 30001)
    res = simulate(tire2, rig, y0=y0, t_end_s=3.0, t_eval_s=t, drum="frozen", rtol=1e-10,
                   atol=np.array([1e-14, 1e-12, 1e-15, 1e-14, 1e-12, 1e-12]))
    assert res.success, res.message
    late = t > 0.4  # the 52 Hz mode (Re ~ -24 1/s) has died out by then
    measured = envelope_rate(t[late], res.ring_speed_radps[late])
    assert np.sign(measured) == np.sign(sigma)
    assert measured == pytest.approx(sigma, rel=0.05)


def test_quasi_static_criterion_agrees_with_3_state_in_the_fast_bristle_limit(tire2, rigid_rig):
    """Eq. 19 treats friction as the steady-state curve mu = g(v_r). The 3-state LuGre model
    reduces to that when the bristle relaxes infinitely fast (sigma0 -> large, so its rate
    sigma0 v / g far exceeds the ring frequency) and carries no bristle damping (sigma1 -> 0,
    which would otherwise add sigma1 * sigma0-sized damping). Take sigma0 = 1e7 1/m, sigma1 = 0."""
    from scipy.optimize import brentq

    from rigreplay.models import crossings

    fast = dataclasses.replace(tire2, sigma0_per_m=1e7, sigma1_s_per_m=0.0)
    v_qs = brentq(lambda v: quasi_static_margin(fast, rigid_rig, v), 0.5, 30.0)
    v_3 = crossings(fast, rigid_rig, model=3).v_star_mps
    assert v_3 == pytest.approx(v_qs, rel=0.01)
    # with the paper's bristle the dynamic model shifts it, here only slightly (11.29 vs 11.22 m/s)
    assert crossings(tire2, rigid_rig, model=3).v_star_mps == pytest.approx(v_qs, rel=0.05)
