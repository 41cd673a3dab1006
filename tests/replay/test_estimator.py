"""The v* estimator on signals whose answer is known by construction: x(t) = exp(int sigma(v) dt)
sin(phase) with v(t) = v0 - decel t and a chosen sigma(v) (v* where it crosses zero), plus white
noise; and, for the drift term, on the model's own nonlinear simulation (an independent route:
the integrator, not the linearisation)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from rigreplay.models import Drive, crossings, kernel as k, pack
from rigreplay.models.simulate import simulate
from rigreplay.models.stability import abs_describing_function, equilibrium_state
from rigreplay.replay.analysis.estimator import estimate
from rigreplay.replay.analysis.mode_model import ModeModel, mode_model
from rigreplay.replay.analysis.oscillation import EstimatorOptions


def flat_model(f_hz: float = 16.0) -> ModeModel:
    """One mode at a constant frequency, no drift term: the estimator alone."""
    v = np.geomspace(0.05, 30.0, 20)
    z = np.zeros(v.size)
    return ModeModel(v, np.full((v.size, 1), f_hz), z, z, z, 0.27)


def synthetic(sigma_of_v, *, v0=9.0, decel=4.0, v_end=0.0, f_hz=16.0, noise=0.0, a0=1.0, fs=1000.0, seed=0):
    t = np.arange(0, (v0 - v_end) / decel, 1.0 / fs)
    v = v0 - decel * t
    sig = sigma_of_v(v)
    amp = a0 * np.exp(np.concatenate([[0.0], np.cumsum(0.5 * (sig[1:] + sig[:-1]) * np.diff(t))]))
    x = amp * np.sin(2 * np.pi * f_hz * t + 0.3) + noise * np.random.default_rng(seed).standard_normal(t.size)
    return t, v, x


def run(t, v, x, mm=None, **opt):
    return estimate(t, x, t, v, mm or flat_model(), EstimatorOptions(model_shape=False, **opt))


def test_constant_growth_rate_is_recovered_from_the_amplitude_up_to_both_ends():
    t, v, x = synthetic(lambda v: np.full_like(v, -1.5), noise=0.001)
    e = run(t, v, x)
    a = e.amplitude
    # the windows reach within a quarter window (2.5 periods / 4 = 39 ms) of both ends
    assert a.t_s[0] - t[0] < 0.045 and t[-1] - a.t_s[-1] < 0.045
    np.testing.assert_allclose(np.log(a.amplitude_radps[:20]), -1.5 * a.t_s[:20], atol=0.01)
    s, _ = e.fit.sigma(np.array([1.0, 4.0, 8.0]))
    np.testing.assert_allclose(s, -1.5, atol=0.03)
    assert e.v_star.status == "stable_above_floor"


@pytest.mark.parametrize(("v_star", "slope", "v0"), [(1.5, 2.0, 4.0), (3.0, 0.6, 9.0), (4.7, 0.6, 9.0), (6.5, 0.6, 9.0),
                                                     (8.5, 0.6, 9.0)])
def test_v_star_of_an_analytic_oscillation_anywhere_in_the_event(v_star, slope, v0):
    # sigma = slope (v* - v): decays above v*, grows below (steeper at low speed, as sigma(v) of a
    # Stribeck curve is); 8.5 sits 0.14 s after the start
    t, v, x = synthetic(lambda v: slope * (v_star - v), v0=v0, noise=0.005, a0=1.0 if v_star < 5 else 0.2)
    e = run(t, v, x)
    assert e.v_star.status == "measured"
    assert e.v_star.v_star_mps == pytest.approx(v_star, abs=0.1)
    lo, hi = e.v_star.ci_mps
    assert lo < v_star < hi and hi - lo < 0.6


def test_growth_from_the_start_is_a_lower_bound():
    t, v, x = synthetic(lambda v: 0.5 * (12.0 - v), noise=0.002, a0=0.01, v_end=4.0)
    vs = run(t, v, x).v_star
    assert vs.status == "above" and vs.v_star_mps is None
    assert 7.0 < vs.bound_mps <= 9.0  # v* >= bound, and the bound is inside the data


def test_decay_into_the_noise_is_not_observable_and_a_log_that_stops_early_is_an_upper_bound():
    t, v, x = synthetic(lambda v: np.full_like(v, -6.0), noise=0.01, v0=9.0)  # gone into the noise by ~7 m/s
    vs = run(t, v, x).v_star
    assert vs.status == "not_observable" and vs.amplitude_to_noise < 3
    t, v, x = synthetic(lambda v: np.full_like(v, -0.5), noise=0.001, v0=9.0, v_end=5.0)
    vs = estimate(t, x, t, v, flat_model(), EstimatorOptions(model_shape=False), log_ends_mid_event=True).v_star
    assert vs.status == "below" and 5.0 <= vs.bound_mps <= 9.0


def test_noise_only_is_not_observable():
    t = np.arange(0, 2.0, 1e-3)
    v = 9.0 - 4.0 * t
    x = 0.02 * np.random.default_rng(3).standard_normal(t.size)
    assert run(t, v, x).v_star.status == "not_observable"


def test_other_modes_in_the_window_do_not_bias_the_amplitude():
    t, v, x = synthetic(lambda v: np.full_like(v, -1.0), noise=0.002)
    x = x + 0.8 * np.exp(-3 * t) * np.sin(2 * np.pi * 52.0 * t)  # a decaying hub mode at 52 Hz
    vv = np.geomspace(0.05, 30.0, 20)
    z = np.zeros(vv.size)
    mm = ModeModel(vv, np.c_[np.full(vv.size, 16.0), np.full(vv.size, 52.0)], z, z, z, 0.27)
    s, _ = run(t, v, x, mm).fit.sigma(np.array([2.0, 5.0, 8.0]))
    np.testing.assert_allclose(s, -1.0, atol=0.05)


def test_frequency_off_by_ten_percent_is_corrected_from_the_data():
    t, v, x = synthetic(lambda v: 0.6 * (4.0 - v), noise=0.005, f_hz=17.6)
    e = run(t, v, x, flat_model(16.0))
    assert np.median(e.amplitude.frequency_hz) == pytest.approx(17.6, rel=0.01)
    assert e.v_star.v_star_mps == pytest.approx(4.0, abs=0.1)


def test_describing_function_of_abs_is_the_first_harmonic_gain():
    for r in (0.0, 0.2, 0.5, 0.9, 1.0, 1.5, -0.4):
        # b1 / A of |r + sin(phi)|, by quadrature
        b1 = integrate.quad(lambda p, r=r: abs(r + np.sin(p)) * np.sin(p), 0, 2 * np.pi, limit=200)[0] / np.pi
        assert abs_describing_function(r) == pytest.approx(b1, abs=1e-6)


def test_drift_term_recovers_the_frozen_v_star_of_a_small_oscillation(tire2, rig):
    """A locked ring on a drum decelerating at 7 m/s^2, started at its equilibrium with no kick:
    the oscillation (A ~ 0.01 rad/s) is as small as the ring's drift (~0.016 rad/s), so its
    amplitude bottoms out well below the frozen v*; the drift term puts it back."""
    import dataclasses

    tire = dataclasses.replace(tire2, kt_table=None, kt_nm_per_rad=8000.0)
    v_true = crossings(tire, rig).v_star_mps
    p, tab = pack(tire, rig)
    v0, decel = 9.0, 7.0
    t = np.arange(0, (v0 - 0.4) / decel, 5e-4)
    drive = Drive(t, v0 - decel * t, np.full(t.size, rig.normal_load_n))
    y0 = equilibrium_state(v0, p, tab)
    y0[k.V] = v0
    ring = simulate(tire, rig, y0=y0, t_end_s=float(t[-1]), t_eval_s=t, drum="driven", drive=drive,
                    rtol=1e-9, atol=np.full(6, 1e-12)).ring_speed_radps
    mm = mode_model(tire, rig, model=None, normal_load_n=rig.normal_load_n, v_max_mps=v0)
    with_term = estimate(t, ring, t, drive.dyno_speed_mps, mm, EstimatorOptions()).v_star.v_star_mps
    without = estimate(t, ring, t, drive.dyno_speed_mps, mm, EstimatorOptions(drift_correction=False)).v_star.v_star_mps
    assert with_term == pytest.approx(v_true, abs=0.15)
    assert v_true - without > 0.25
