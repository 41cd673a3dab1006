"""Identification routines on signals whose parameters are known by construction."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rigreplay.models import kernel as k
from rigreplay.models.identify import DrumEvent, drum_speed_model, fit_damping, fit_friction, fit_modes, model_modes


def test_drum_speed_with_constant_friction_is_a_straight_line(tire2, rig):
    tire = dataclasses.replace(tire2, mu_s=0.8, mu_c=0.8)
    t = np.linspace(0, 2, 2001)
    ev = DrumEvent(t, 10.0 - 0.8 * 2100 / rig.drum_mass_kg * t, np.full(t.size, 2100.0))
    v = drum_speed_model(ev, 0.8, 0.8, tire, rig, v_min_mps=0.3)
    np.testing.assert_allclose(v, 10.0 - 0.8 * 2100 / rig.drum_mass_kg * t, atol=1e-9)


def test_friction_fit_recovers_a_trajectory_integrated_by_scipy(tire1, rig):
    mu_s, mu_c = 1.23, 0.71
    fz = lambda t: 2100 + 30 * np.sin(3 * t)  # noqa: E731

    def rhs(t, y):
        return [-k.stribeck(max(y[0], 0.0), mu_s, mu_c, tire1.vs_mps, tire1.alpha) * fz(t) / rig.drum_mass_kg]

    events = []
    for v0 in (9.0, 7.0):
        t = np.arange(0, 1.6, 1e-3)
        sol = solve_ivp(rhs, (0, t[-1]), [v0], t_eval=t, method="DOP853", rtol=1e-10, atol=1e-12)
        noise = np.random.default_rng(int(v0)).normal(0, 0.003, t.size)
        events.append(DrumEvent(t, sol.y[0] + noise, fz(t)))
    fit = fit_friction(events, tire1, rig)
    assert fit.mu_s == pytest.approx(mu_s, rel=0.005) and fit.mu_c == pytest.approx(mu_c, rel=0.005)
    assert fit.n_tests == 2 and fit.residual_rms_mps == pytest.approx(0.003, rel=0.2)


def test_fit_modes_recovers_two_damped_sinusoids():
    t = np.arange(0, 0.4, 1e-3)
    x = (3e-3 * np.exp(-1.2 * t) * np.sin(2 * np.pi * 16.3 * t + 0.4)
         + 2e-3 * np.exp(-24.0 * t) * np.sin(2 * np.pi * 52.0 * t + 2.0) + 1e-3 + 1e-4 * t)
    x = x + np.random.default_rng(1).normal(0, 2e-5, t.size)
    modes, trend, rms = fit_modes(t, x, [(-1.0, 16.0), (-20.0, 50.0)])
    by_f = sorted(modes, key=lambda m: m.frequency_hz)
    assert by_f[0].sigma_per_s == pytest.approx(-1.2, abs=0.1) and by_f[0].frequency_hz == pytest.approx(16.3, abs=0.05)
    assert by_f[1].sigma_per_s == pytest.approx(-24.0, abs=0.5) and by_f[1].frequency_hz == pytest.approx(52.0, abs=0.1)
    assert rms == pytest.approx(2e-5, rel=0.2)
    assert trend[0] == pytest.approx(1e-3, abs=5e-5)


def test_damping_fit_recovers_ct_from_the_models_own_modes(tire2, rig):
    """A twist signal made of the frozen model's modes for C_T = 1.3: the fit must return 1.3."""
    ct_true = 1.3
    v, fz = np.full(5, 8.0), np.full(5, 2100.0)
    mm = model_modes(tire2, rig, ct_true, v, fz)[0]
    t = np.arange(0, 0.37, 1e-3)
    x = sum(4e-3 / (j + 1) * np.exp(s * t) * np.sin(2 * np.pi * f * t + j) for j, (s, f) in enumerate(mm))
    x = x + np.random.default_rng(2).normal(0, 1e-5, t.size)
    fit = fit_damping(t, x, np.full(t.size, 8.0), np.full(t.size, 2100.0), tire2, rig)
    assert fit.ct_nms_per_rad == pytest.approx(ct_true, rel=0.05)
    assert fit.ct_se_nms_per_rad < 0.3


def test_damping_fit_refuses_a_growing_oscillation(tire2, rig):
    t = np.arange(0, 0.4, 1e-3)
    x = 1e-3 * np.exp(2.0 * t) * np.sin(2 * np.pi * 16.0 * t)
    with pytest.raises(ValueError, match="does not decay|did not converge|no C_T"):
        fit_damping(t, x, np.full(t.size, 3.0), np.full(t.size, 2100.0), tire2, rig)
