"""Identification routines on signals whose parameters are known by construction."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rigreplay.models import kernel as k
from rigreplay.models.identify import DrumEvent, drum_speed_model, fit_friction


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


def test_the_measured_slip_removes_the_bias_of_a_swinging_ring(tire2, rigid_rig):
    """The whole model (coupled drum, rigid rig: the ring swings by ~10 rad/s below v* = 11 m/s),
    integrated by the project's Rosenbrock solver: fitted from its drum and ring speed the friction
    comes back within 0.3 %; fitted as if the ring were still, it is several % off."""
    from rigreplay.models.simulate import locked_initial_state, simulate

    y0 = locked_initial_state(tire2, rigid_rig, v0_mps=10.0, ring_speed_radps=3.0)
    t = np.arange(0.0, 2.2, 1e-3)
    res = simulate(tire2, rigid_rig, y0=y0, t_end_s=float(t[-1]), t_eval_s=t, drum="coupled", rtol=1e-8)
    ok = np.isfinite(res.dyno_speed_mps)
    t, v, w = t[ok], res.dyno_speed_mps[ok], res.ring_speed_radps[ok]
    assert np.nanmax(np.abs(w[t > 1.0])) > 5.0  # the ring does swing
    fz = np.full(t.size, rigid_rig.normal_load_n)
    with_slip = fit_friction([DrumEvent(t, v, fz, w)], tire2, rigid_rig)
    still = fit_friction([DrumEvent(t, v, fz)], tire2, rigid_rig)
    assert with_slip.mu_s == pytest.approx(tire2.mu_s, rel=3e-3) and with_slip.mu_c == pytest.approx(tire2.mu_c, rel=3e-3)
    assert abs(still.mu_s - tire2.mu_s) / tire2.mu_s > 0.01 or abs(still.mu_c - tire2.mu_c) / tire2.mu_c > 0.01


def test_the_block_jackknife_of_a_mean_is_the_grouped_formula():
    """For a constant fitted to n samples in g equal contiguous blocks, the delete-a-block
    jackknife's variance is sum (block mean - mean)^2 / (g (g - 1)) exactly: with white noise
    and with a drift the constant cannot represent (then it is the drift's spread)."""
    from rigreplay.models.identify import block_jackknife_sd

    g, n = 5, 1000
    for y in (np.random.default_rng(3).normal(2.0, 0.1, n), np.linspace(0.0, 1.0, n)):
        sd = block_jackknife_sd(lambda x, y=y: x[0] - y, np.array([y.mean()]), n, blocks=g)
        means = y.reshape(g, -1).mean(axis=1)
        assert sd[0] == pytest.approx(np.sqrt(np.sum((means - y.mean()) ** 2) / (g * (g - 1))), rel=1e-6)


def test_a_fading_friction_widens_the_friction_fits_interval(tire1, rig):
    """A drum whose friction fades by 20 % over the event (a law the Stribeck curve cannot be):
    the residual-scaled sd does not see it, the block jackknife does (its sd many times larger);
    on the right law the two agree to within a factor 2 (both measure the noise's spread)."""
    from rigreplay.models.identify import fit_friction_event

    mu_s, mu_c = 1.23, 0.71
    ratio = {}
    for fade in (0.0, 0.2):
        def rhs(t, y, fade=fade):
            g = k.stribeck(max(y[0], 0.0), mu_s, mu_c, tire1.vs_mps, tire1.alpha)
            return [-g * (1 - fade * t / 1.5) * 2100 / rig.drum_mass_kg]

        t = np.arange(0, 1.6, 1e-3)
        sol = solve_ivp(rhs, (0, t[-1]), [9.0], t_eval=t, method="DOP853", rtol=1e-10, atol=1e-12)
        ev = DrumEvent(t, sol.y[0] + np.random.default_rng(1).normal(0, 0.003, t.size), np.full(t.size, 2100.0))
        plain, jk = fit_friction_event(ev, tire1, rig, jackknife_blocks=0), fit_friction_event(ev, tire1, rig)
        ratio[fade] = min(jk.se(x) / plain.se(x) for x in ("mu_s", "mu_c"))
        assert jk.values == plain.values  # the jackknife widens, it does not move the value
    assert 1.0 <= ratio[0.0] <= 2.0 and ratio[0.2] > 10
