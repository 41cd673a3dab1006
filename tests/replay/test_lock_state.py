"""The state at lock from the measured speeds (replay/analysis/lock_state.py), the brake shapes
of the simulator, and the model alongside on logs without a twist channel."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rigreplay.models import kernel as k
from rigreplay.models import load_rig, load_tire, pack
from rigreplay.models.simulate import simulate
from rigreplay.models.stability import equilibrium_state
from rigreplay.replay.analysis.lock_state import estimate_lock_state

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
TIRE, RIG = load_tire(SAMPLES / "tires/tire2.toml"), load_rig(SAMPLES / "rig.toml")


def _measured(y0, *, v=9.0, dt=1e-3, dur=0.3, noise=0.0, seed=0, rig=RIG):
    t = np.arange(0.0, dur, dt)
    res = simulate(TIRE, rig, y0=y0, t_end_s=float(t[-1]), t_eval_s=t, drum="frozen", normal_load_n=2100.0)
    rng = np.random.default_rng(seed)
    return t, {"ring_speed_radps": res.y[:, k.W_R] + noise * rng.standard_normal(t.size),
               "wheel_speed_radps": res.y[:, k.W_W] + noise * rng.standard_normal(t.size)}


@pytest.mark.parametrize("refine", [False, True])
def test_a_small_deviation_is_recovered_from_ring_and_hub_speed(refine):
    """Near the equilibrium the integrator's own trajectory (an independent route from the
    matrix exponential) gives back the state it started from: twist, ring and hub speed, hub angle."""
    p, tab = pack(TIRE, RIG, normal_load_n=2100.0)
    y_eq = equilibrium_state(9.0, p, tab)
    y0 = y_eq.copy()
    y0[k.TH_R] += 2e-3
    y0[k.W_R] += 0.4
    y0[k.TH_W] -= 1e-3
    y0[k.W_W] += 0.3
    t, meas = _measured(y0)

    def window(y, tau):
        return simulate(TIRE, RIG, y0=y, t_end_s=float(tau[-1]), t_eval_s=tau, drum="frozen", normal_load_n=2100.0).y

    got = estimate_lock_state(p, tab, t_s=t, measured=meas, t_lock_s=0.0, v_lock_mps=9.0, window_s=0.25,
                              simulate_window=window if refine else None)
    assert got.channels == ("ring_speed_radps", "wheel_speed_radps")
    for s, tol in ((k.TH_R, 5e-5), (k.W_R, 0.02), (k.TH_W, 5e-5), (k.W_W, 0.02)):
        assert got.y0[s] == pytest.approx(y0[s], abs=tol), s


def test_a_large_deviation_needs_the_nonlinear_refinement():
    """The twist 0.08 rad from its equilibrium (a step brake): the stiffness table is far from
    linear over that span; the refined estimate predicts the next cycles, the linear one less well."""
    p, tab = pack(TIRE, RIG, normal_load_n=2100.0)
    y0 = equilibrium_state(9.0, p, tab)
    y0[k.TH_R] -= 0.06
    y0[k.W_R] -= 4.0
    t, meas = _measured(y0, noise=0.02, dur=0.8)

    def window(y, tau):
        return simulate(TIRE, RIG, y0=y, t_end_s=float(tau[-1]), t_eval_s=tau, drum="frozen", normal_load_n=2100.0).y

    errs = {}
    for refine in (False, True):
        got = estimate_lock_state(p, tab, t_s=t, measured=meas, t_lock_s=0.0, v_lock_mps=9.0, window_s=0.25,
                                  simulate_window=window if refine else None)
        pred = simulate(TIRE, RIG, y0=got.y0, t_end_s=float(t[-1]), t_eval_s=t, drum="frozen",
                        normal_load_n=2100.0).ring_speed_radps
        errs[refine] = float(np.sqrt(np.mean((pred - meas["ring_speed_radps"]) ** 2)))
    signal = float(np.sqrt(np.mean(meas["ring_speed_radps"] ** 2)))
    assert errs[True] < 0.05 * signal  # close to the 0.02 rad/s noise
    assert errs[True] < errs[False]


def test_a_rigid_rig_uses_the_ring_speed_alone():
    rig = load_rig(SAMPLES / "rig.toml")
    from dataclasses import replace

    rig = replace(rig, suspension="rigid")
    p, tab = pack(TIRE, rig, normal_load_n=2100.0)
    y0 = equilibrium_state(9.0, p, tab)
    y0[k.TH_R] += 3e-3
    t, meas = _measured(y0, rig=rig)
    got = estimate_lock_state(p, tab, t_s=t, measured=meas, t_lock_s=0.0, v_lock_mps=9.0)
    assert got.channels == ("ring_speed_radps",)
    assert got.y0[k.TH_R] == pytest.approx(y0[k.TH_R], abs=5e-5)


def test_brake_shapes_follow_their_formulas():
    p = np.zeros(k.NP)
    p[k.TB_T0], p[k.TB_RATE], p[k.TB_MAX] = 1.0, 6000.0, 1500.0
    for shape, at_half_tau in ((k.TB_RAMP, 750.0), (k.TB_STEP, 1500.0),
                               (k.TB_EXPONENTIAL, 1500.0 * (1 - np.exp(-0.5)))):
        p[k.TB_SHAPE] = shape
        assert k.brake_torque(0.99, p) == 0.0
        # tau = max / rate = 0.25 s; half of it after the start
        assert k.brake_torque(1.125, p) == pytest.approx(at_half_tau, rel=1e-12)
        assert k.brake_torque(10.0, p) == pytest.approx(1500.0, rel=1e-6)


@pytest.mark.slow
def test_model_alongside_without_a_twist_channel_after_a_step_brake(tmp_path):
    """The issue's target on simulated logs without a twist channel: RMS error of the predicted
    ring speed over the first second after lock <= 30 % of the measured signal's RMS."""
    from rigreplay.decoders.recording import open_recording
    from rigreplay.replay.analysis.events import find_events
    from rigreplay.replay.analysis.model_alongside import run_alongside
    from rigreplay.replay.cli import main

    cmap = tmp_path / "no_twist.toml"
    cmap.write_text("[roles.ring_twist_rad]\nsources = []\n")
    for shape in ("step", "exponential"):
        log = tmp_path / f"{shape}.blf"
        assert main(["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
                     "-o", str(log), "--brake-shape", shape, "--seed", "7"]) == 0
        rec = open_recording(log, channels=cmap)
        assert "ring_twist_rad" not in rec.frame.columns
        ev = find_events(rec)[0]
        run = run_alongside(TIRE, RIG, rec.frame, ev.i_rest, ev.i_end)
        t = rec.frame["t_s"].to_numpy()[ev.i_rest:ev.i_end]
        ring = rec.frame["ring_speed_radps"].to_numpy()[ev.i_rest:ev.i_end]
        m = (t - t[0] <= 1.0) & np.isfinite(ring)
        err = np.sqrt(np.mean((run.ring_speed_radps[m] - ring[m]) ** 2))
        assert err <= 0.3 * np.sqrt(np.mean(ring[m] ** 2)), shape


def test_a_required_role_cannot_be_mapped_to_nothing(tmp_path):
    from rigreplay.decoders.channels import MappingError, load_map

    bad = tmp_path / "bad.toml"
    bad.write_text("[roles.ring_speed_radps]\nsources = []\n")
    with pytest.raises(MappingError, match="cannot be empty"):
        load_map(bad)
    ok = tmp_path / "ok.toml"
    ok.write_text("[roles.ring_twist_rad]\nsources = []\n")
    assert load_map(ok).roles["ring_twist_rad"] == ()
