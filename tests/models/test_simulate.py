"""The integrator against closed forms and scipy's Radau; braking events end cleanly."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from rigreplay.models import kernel as k
from rigreplay.models import pack
from rigreplay.models.rosenbrock import integrate
from rigreplay.models.simulate import DEFAULT_ATOL, locked_initial_state, simulate


def test_rosenbrock_on_the_unloaded_ring_matches_the_damped_oscillator(tire1, rigid_rig):
    """F_z -> 0 leaves the ring a linear damped oscillator (closed form) while the bristle
    stays a stiff mode (-sigma0 v / g ~ -8000 1/s): the integrator must handle both."""
    J, C, K = tire1.jr_kgm2, tire1.ct_nms_per_rad, tire1.kt_nm_per_rad
    p, tab = pack(tire1, rigid_rig, drum="frozen", normal_load_n=1e-12)
    y0 = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 10.0])
    t_eval = np.linspace(0, 0.5, 501)
    out = np.zeros((t_eval.size, 6))
    last = np.zeros(6)
    status, t_end, *_ = integrate(0.0, 0.5, y0, p, tab, t_eval, 1e-8, DEFAULT_ATOL * 1e-4, 1e-6, 10**6, -1, 0.0,
                                  False, out, last)
    assert status == 0 and t_end == pytest.approx(0.5)
    zeta_w = C / (2 * J)
    wd = np.sqrt(K / J - zeta_w**2)
    ref = 0.01 * np.exp(-zeta_w * t_eval) * (np.cos(wd * t_eval) + zeta_w / wd * np.sin(wd * t_eval))
    # rtol 1e-8 per step, accumulated over ~30 periods, plus the Hermite dense output
    assert np.abs(out[:, 0] - ref).max() < 1e-5 * 0.01
    assert last[0] == pytest.approx(ref[-1], abs=1e-7)
    assert np.all(np.abs(out[:, 2]) <= 1.01 * tire1.mu_s / tire1.sigma0_per_m)  # bristle bounded by g/sigma0


def test_braking_event_agrees_with_radau(tire2, rig):
    y0 = locked_initial_state(tire2, rig, v0_mps=6.0, ring_speed_radps=0.5)
    t = np.linspace(0, 0.8, 801)
    ours = simulate(tire2, rig, y0=y0, t_end_s=0.8, t_eval_s=t)
    p, tab = pack(tire2, rig, drum="coupled")

    def fun(_t, y):
        out = np.empty(6)
        k.rhs.py_func(_t, y, p, tab, out)
        return out

    ref = solve_ivp(fun, (0, 0.8), y0, method="Radau", rtol=1e-8, atol=DEFAULT_ATOL * 1e-2, t_eval=t)
    peak = np.abs(ref.y[k.W_R]).max()
    assert np.abs(ours.ring_speed_radps - ref.y[k.W_R]).max() < 0.01 * peak
    np.testing.assert_allclose(ours.dyno_speed_mps, ref.y[k.V], rtol=1e-5)


def test_braking_event_ends_cleanly_at_drum_rest(tire2, rig):
    y0 = locked_initial_state(tire2, rig, v0_mps=10.0, ring_speed_radps=0.5)
    res = simulate(tire2, rig, y0=y0, t_end_s=4.0)
    assert res.status == 1 and res.success and "rest" in res.message
    # independent route: M dv/dt = -g(v) F_z with the steady friction gives the stopping time
    g = lambda v: tire2.mu_c + (tire2.mu_s - tire2.mu_c) * np.exp(-((v / tire2.vs_mps) ** tire2.alpha))
    t_stop = quad(lambda v: rig.drum_mass_kg / (g(v) * rig.normal_load_n), 0, 10.0)[0]
    assert res.t_rest_s == pytest.approx(t_stop, rel=0.01)
    before = res.t_s <= res.t_rest_s
    assert np.all(np.isfinite(res.y[before])) and np.all(res.dyno_speed_mps[before] >= 0)
    assert np.all(np.isnan(res.y[~before]))
    assert res.n_steps < 20000  # no stall as v -> 0


def test_hold_at_rest_continues_with_the_drum_stopped(tire2, rig):
    y0 = locked_initial_state(tire2, rig, v0_mps=3.0, ring_speed_radps=0.2)
    res = simulate(tire2, rig, y0=y0, t_end_s=2.0, hold_at_rest=True)
    assert res.success and res.t_rest_s < 2.0
    after = res.t_s > res.t_rest_s
    assert np.all(np.isfinite(res.y)) and np.all(res.dyno_speed_mps[after] == 0.0)


def test_bad_arguments_raise_value_error(tire2, rig):
    y0 = locked_initial_state(tire2, rig, v0_mps=3.0)
    with pytest.raises(ValueError, match="t_end_s"):
        simulate(tire2, rig, y0=y0, t_end_s=-1)
    with pytest.raises(ValueError, match="y0"):
        simulate(tire2, rig, y0=y0[:3], t_end_s=1)
    with pytest.raises(ValueError, match="drive"):
        simulate(tire2, rig, y0=y0, t_end_s=1, drum="driven")


def test_too_few_steps_is_reported_not_raised(tire2, rig):
    y0 = locked_initial_state(tire2, rig, v0_mps=3.0, ring_speed_radps=0.2)
    res = simulate(tire2, rig, y0=y0, t_end_s=1.0, max_steps=5)
    assert res.status == -2 and not res.success and "too many" in res.message
