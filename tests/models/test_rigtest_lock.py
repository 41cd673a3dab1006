"""The rig simulator's lock models (models/rigtest.py ``LOCK_MODELS``): each brings the hub to rest
the way its docstring says, and the truth's t_lock_s is where the hub is released onto the
suspension. Short tests (v0 6 m/s, a short spin-up)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rigreplay.models import kernel as k
from rigreplay.models.errors import ArgumentError
from rigreplay.models.rigtest import LOCK_MODELS, PHASES, RigTestPlan, run_test, second_order_brake_nm

SHORT = dict(v0_mps=6.0, spin_up_s=1.0, settle_s=0.5, tail_s=0.2)
LOCK = 0.05  # RigTestPlan.lock_speed_radps


def _plan(**kw) -> RigTestPlan:
    return RigTestPlan(**SHORT, **kw)


@pytest.fixture(scope="module")
def runs(tire2, rig):
    plans = {
        "brake": _plan(),
        "kinematic": _plan(lock_model="kinematic", lock_tau_s=0.04),
        "decel": _plan(lock_model="decel", hub_decel_radps2=250.0),
        "stiction": _plan(lock_model="stiction", brake_shape="step", brake_max_nm=700.0, static_brake_torque_nm=760.0),
        "overshoot": _plan(lock_model="overshoot", brake_max_nm=900.0),
    }
    return {name: (plan, run_test(tire2, rig, plan)) for name, plan in plans.items()}


def _approach(tr):
    s = (tr.t_s >= tr.t_brake_s) & (tr.t_s < tr.t_lock_s)
    return tr.t_s[s], tr.y[s]


def test_the_registry_is_what_the_cli_offers():
    from rigreplay.replay.commands.simulate import LOCK_MODEL_NAMES

    assert tuple(LOCK_MODELS) == LOCK_MODEL_NAMES


@pytest.mark.parametrize("name", list(LOCK_MODELS))
def test_t_lock_is_where_the_hub_reaches_rest_and_is_released(runs, name):
    _, tr = runs[name]
    before, after = tr.t_s < tr.t_lock_s, tr.t_s > tr.t_lock_s
    i = np.flatnonzero(before)[-1]
    assert tr.phase[i] == PHASES["braking"] and tr.phase[i + 1] == PHASES["locked"]
    w_before = tr.y[i, k.W_W]
    assert LOCK < w_before < LOCK + 1.0  # about to reach the threshold: at most half a ms of deceleration away
    j = np.flatnonzero(after)[0]
    assert abs(tr.y[j, k.W_W]) < 1.0 and abs(tr.y[j, k.TH_W]) < 1e-3  # on the suspension, from rest, undeflected
    np.testing.assert_allclose(tr.t_s[after][:3] - tr.t_s[j], [0.0, 5e-4, 1e-3], atol=1e-9)  # the truth stays uniform


def test_kinematic_hub_follows_the_exponential_to_the_threshold(runs):
    plan, tr = runs["kinematic"]
    t, y = _approach(tr)
    w0 = y[0, k.W_W] * np.exp((t[0] - tr.t_brake_s) / plan.lock_tau_s)  # the hub's speed at the onset
    expected = w0 * np.exp(-(t - tr.t_brake_s) / plan.lock_tau_s)
    np.testing.assert_allclose(y[:, k.W_W], expected, rtol=1e-6, atol=1e-6)  # the solver's tolerance
    assert tr.t_lock_s == pytest.approx(tr.t_brake_s + plan.lock_tau_s * np.log(w0 / LOCK), abs=1e-6)
    assert np.ptp(y[:, k.W_R] - y[:, k.W_W]) > 5.0  # the ring swings about the creeping hub
    assert np.all(tr.brake_torque_nm[tr.t_s > tr.t_brake_s + 1e-9] == plan.brake_max_nm)  # in full from the onset on


def test_a_sharp_kinematic_lock_leaves_ring_amplitudes_of_several_rad_per_s(tire2, rig):
    tr = run_test(tire2, rig, _plan(lock_model="kinematic", lock_tau_s=0.02))
    s = (tr.t_s > tr.t_lock_s + 0.05) & (tr.t_s < tr.t_lock_s + 0.25)
    assert 5.0 < np.ptp(tr.y[s, k.W_R]) / 2 < 20.0


def test_decel_hub_decelerates_at_the_set_rate_to_an_abrupt_stop(runs):
    plan, tr = runs["decel"]
    t, y = _approach(tr)
    slope, w0 = np.polyfit(t - tr.t_brake_s, y[:, k.W_W], 1)
    assert slope == pytest.approx(-plan.hub_decel_radps2, rel=1e-6)
    np.testing.assert_allclose(np.diff(y[:, k.W_W]) / np.diff(t), -plan.hub_decel_radps2, rtol=1e-5)
    assert tr.t_lock_s == pytest.approx(tr.t_brake_s + (w0 - LOCK) / plan.hub_decel_radps2, abs=1e-6)


def test_stiction_that_never_slips_is_the_brake_model(tire2, rig, runs):
    plan, tr = runs["brake"]
    stuck = run_test(tire2, rig, dataclasses.replace(plan, lock_model="stiction", static_brake_torque_nm=1e6))
    assert stuck.slips_s == () and stuck.brake_held
    np.testing.assert_array_equal(stuck.y, tr.y)
    assert stuck.t_lock_s == tr.t_lock_s


def test_stiction_pads_slip_above_the_static_torque_and_stick_again(runs, rig):
    plan, tr = runs["stiction"]
    assert tr.slips_s and not tr.brake_held
    assert all(tr.t_lock_s < a < b for a, b in tr.slips_s)
    locked = tr.phase == PHASES["locked"]
    pad = rig.kst_nm_per_rad * tr.y[:, k.TH_W] + rig.cst_nms_per_rad * tr.y[:, k.W_W]
    assert np.all(np.abs(pad[locked]) <= plan.static_brake_torque_nm)  # stuck, it holds
    for a, b in tr.slips_s:
        i = np.searchsorted(tr.t_s, a)
        assert tr.phase[i] == PHASES["braking"] and abs(pad[i - 1]) > 0.9 * plan.static_brake_torque_nm
        j = np.searchsorted(tr.t_s, b)
        assert tr.phase[j] == PHASES["locked"]  # re-stuck, with the knuckle carrying the kinetic torque
        assert pad[j] == pytest.approx(plan.brake_max_nm, rel=1e-6)


def test_stiction_needs_static_above_kinetic(tire2, rig):
    with pytest.raises(ArgumentError, match="static_brake_torque_nm"):
        run_test(tire2, rig, _plan(lock_model="stiction", brake_max_nm=900.0, static_brake_torque_nm=800.0))


def test_overshoot_brake_torque_is_the_second_order_response(runs):
    plan, tr = runs["overshoot"]
    x = np.linspace(0.0, 0.5, 200001)
    torque = second_order_brake_nm(plan, x)
    assert torque.max() == pytest.approx(plan.brake_max_nm * (1 + plan.brake_overshoot), rel=1e-6)
    assert torque[-1] == pytest.approx(plan.brake_max_nm, rel=1e-3)
    s = tr.t_s >= tr.t_brake_s
    np.testing.assert_allclose(tr.brake_torque_nm[s][:200], second_order_brake_nm(plan, tr.t_s[s][:200] - tr.t_brake_s))
    assert tr.brake_torque_nm.max() == pytest.approx(plan.brake_max_nm * (1 + plan.brake_overshoot), rel=1e-3)


def test_an_unknown_lock_model_is_an_argument_error(tire2, rig):
    with pytest.raises(ArgumentError, match="lock_model"):
        run_test(tire2, rig, _plan(lock_model="instant"))
