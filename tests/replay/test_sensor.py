"""The ring sensor's response (replay/analysis/sensor.py): against the first-order filter's
analytic gain and phase, and recovered with the state at lock from a simulated oscillation
seen through a known latency and low-pass."""
from __future__ import annotations

import numpy as np
import pytest

from rigreplay.models import kernel as k
from rigreplay.models import pack
from rigreplay.models.simulate import simulate
from rigreplay.models.stability import equilibrium_state
from rigreplay.replay.analysis.lock_state import estimate_lock_state
from rigreplay.replay.analysis.sensor import SensorResponse

from .test_lock_state import RIG, TIRE, _measured


def test_a_sine_through_the_low_pass_and_the_latency():
    f_hz, lag_s, delay_s = 20.0, 0.004, 0.003
    t = np.arange(0.0, 2.0, 1e-4)
    out = SensorResponse(delay_s, lag_s).apply(t, np.sin(2 * np.pi * f_hz * t))
    w = 2 * np.pi * f_hz
    gain, phase = 1 / np.hypot(1, w * lag_s), -np.arctan(w * lag_s) - w * delay_s  # analytic, settled
    late = t > 0.5
    want = gain * np.sin(w * t[late] + phase)
    np.testing.assert_allclose(out[late], want, atol=2e-3)
    assert SensorResponse().apply(t, np.sin(w * t)) is not None and SensorResponse().is_none


def test_the_latency_and_low_pass_are_fitted_with_the_state_at_lock():
    """Ring and hub from the model; the ring seen through 4 ms of latency and a 3 ms lag (a 53 Hz
    corner): the refinement finds both, and the state, within a fraction of a millisecond."""
    p, tab = pack(TIRE, RIG, normal_load_n=2100.0)
    y0 = equilibrium_state(9.0, p, tab)
    y0[k.W_R] += 3.0
    y0[k.W_W] += 2.0
    t, meas = _measured(y0, noise=0.01)
    truth = SensorResponse(0.004, 0.003)
    meas["ring_speed_radps"] = truth.apply(t, meas["ring_speed_radps"])

    def window(y, tau):
        return simulate(TIRE, RIG, y0=y, t_end_s=float(tau[-1]), t_eval_s=tau, drum="frozen", normal_load_n=2100.0).y

    got = estimate_lock_state(p, tab, t_s=t, measured=meas, t_lock_s=0.0, v_lock_mps=9.0, window_s=0.25,
                              simulate_window=window)
    assert got.ring_sensor.delay_s == pytest.approx(truth.delay_s, abs=5e-4)
    assert got.ring_sensor.lag_s == pytest.approx(truth.lag_s, abs=5e-4)
    assert got.y0[k.W_R] == pytest.approx(y0[k.W_R], abs=0.05)
