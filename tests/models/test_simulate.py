"""The integrator against closed forms and scipy's Radau; braking events end cleanly."""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from scipy.integrate import quad, solve_ivp
from scipy.linalg import expm

from rigreplay.models import kernel as k
from rigreplay.models import pack
from rigreplay.models.rosenbrock import integrate
from rigreplay.models.simulate import DEFAULT_ATOL, locked_initial_state, simulate


@njit
def linear_rhs(t, y, p, tab, out):
    n = y.size
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += p[i * n + j] * y[j]
        out[i] = s


@njit
def linear_jac(t, y, p, tab, out):
    n = y.size
    for i in range(n):
        for j in range(n):
            out[i, j] = p[i * n + j]


def test_rosenbrock_on_a_stiff_linear_system_matches_expm():
    # a lightly damped 60 Hz oscillator beside a 1e5 1/s stiff mode: y(t) = expm(A t) y0
    A = np.array([[0.0, 1.0, 0.0], [-(2 * np.pi * 60) ** 2, -2.0, 50.0], [0.0, 0.0, -1e5]])
    y0 = np.array([0.01, 0.0, 1.0])
    t_eval = np.linspace(0, 0.5, 501)
    out = np.zeros((t_eval.size, 3))
    last = np.zeros(3)
    empty = np.zeros(0)
    status, t_end, n_steps, _, _ = integrate(linear_rhs, linear_jac, 0.0, 0.5, y0, A.ravel(), (empty,) * 6,
                                             t_eval, 1e-8, np.full(3, 1e-12), 1e-6, 10**6, -1, 0.0, False, out, last)
    assert status == 0 and t_end == pytest.approx(0.5)
    ref = np.array([expm(A * t) @ y0 for t in t_eval])
    peak = np.abs(ref[:, 0]).max()
    # rtol 1e-8 per step, ~1e4 steps of global accumulation, plus the Hermite dense output
    assert np.abs(out[:, 0] - ref[:, 0]).max() < 1e-4 * peak
    assert np.all(np.abs(last - ref[-1]) < 1e-4 * np.abs(ref).max(axis=0))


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
