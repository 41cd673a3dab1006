"""The analysis of a recording: events, sigma_meas and v* on the sample logs (the estimator on
analytic signals: test_estimator.py) against the simulator's truth (an independent route: the truth is the model's
own v* at the log's load, and the log is what the simulator's sensors wrote)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rigreplay.decoders.recording import open_recording
from rigreplay.models import crossings, growth_rate
from rigreplay.replay.analysis.analyze import analyze, resolve_parameters

from ..conftest import SAMPLES


def _analyze(name):
    rec = open_recording(SAMPLES / name)
    tire, rig = resolve_parameters(rec, None, None)
    return analyze(rec, tire, rig), json.loads((SAMPLES / f"{name}.truth.json").read_text())


@pytest.fixture(scope="module")
def tire2():
    return _analyze("tire2_v10.blf")


def test_tire2_events_match_the_simulators_truth(tire2):
    a, truth = tire2
    assert len(a.events) == len(truth["events"]) == 1
    ev, tr = a.events[0].event, truth["events"][0]
    off = truth["first_sample_s"]
    assert ev.t_lock_s + off == pytest.approx(tr["t_lock_s"], abs=0.03)
    assert ev.t_stop_s + off == pytest.approx(tr["t_rest_s"], abs=0.05)
    assert ev.t_brake_s + off == pytest.approx(tr["t_brake_s"], abs=0.02)
    assert ev.v_brake_mps == pytest.approx(truth["plans"][0]["v0_mps"], abs=0.15)  # v0, less the road-load coast
    assert ev.v_lock_mps == pytest.approx(tr["v_lock_mps"], abs=0.1)


def test_tire2_v_star_measured_and_model_agree_with_truth(tire2):
    a, truth = tire2
    s = a.events[0].summary()
    assert s.v_star_model_mps == pytest.approx(truth["v_star_mps"], abs=0.05)  # load measured, not nominal
    assert s.v_star_measured_mps == pytest.approx(truth["v_star_mps"], abs=0.25)
    lo, hi = s.v_star_measured_ci_mps
    assert lo < s.v_star_measured_mps < hi and hi - lo < 0.5
    assert abs(s.v_star_difference_mps) < 0.25
    assert s.mode_frequency_hz == pytest.approx(truth["frequency_at_v_star_hz"], rel=0.03)


def test_tire1_has_no_v_star_above_the_floor():
    """v* 0.61 m/s, under the 1 m/s floor: no measured v*, and a status that says why - stable down
    to the floor, or the mode lost in the noise before the floor (the ring's noise here puts the
    last window the mode stands out in at ~1.3 m/s: either is the truth)."""
    a, truth = _analyze("tire1_v10.asc")
    s = a.events[0].summary()
    assert s.v_star_measured_mps is None and s.v_star_measured_ci_mps is None
    assert s.v_star_measured_status in ("stable_above_floor", "not_observable")
    assert s.v_star_model_mps == pytest.approx(truth["v_star_mps"], abs=0.05) and s.v_star_model_mps < 1.0


@pytest.mark.slow
def test_two_events_and_no_event():
    a, truth = _analyze("tire2_two_events.blf")
    assert [round(e.event.t_lock_s, 1) for e in a.events] == [round(e["t_lock_s"], 1) for e in truth["events"]]
    assert all(e.v_star_measured.v_star_mps == pytest.approx(truth["v_star_mps"], abs=0.25) for e in a.events)
    none, _ = _analyze("tire1_coastdown.log")
    assert none.events == [] and "no braking event" in none.notes[0]


def test_model_alongside_follows_the_measured_ring_and_sigma_model_is_the_growth_rate(tire2):
    a, truth = tire2
    ea = a.events[0]
    f = a.recording.frame
    sl = slice(ea.event.i_rest, ea.event.i_end)
    meas = f["ring_speed_radps"].to_numpy()[sl]
    model = ea.model.ring_speed_radps
    ok = np.isfinite(model)
    assert ok.mean() > 0.99
    assert np.corrcoef(meas[ok], model[ok])[0, 1] > 0.85  # in phase over the whole event
    assert 0.6 < np.std(model[ok]) / np.std(meas[ok]) < 1.4  # and of the measured size
    # sigma_model at the event's speeds equals the stability module's growth rate there
    v = np.interp(ea.model.sigma_t_s, f["t_s"].to_numpy()[sl], f["dyno_speed_mps"].to_numpy()[sl])
    k = np.flatnonzero(v > 1.0)[::20]
    ref = growth_rate(a.tire, a.rig, v[k], normal_load_n=ea.model.normal_load_n)
    np.testing.assert_allclose(ea.model.sigma_per_s[k], ref.sigma_per_s, atol=0.05)
    assert ea.model.v_star_mps == pytest.approx(crossings(a.tire, a.rig, normal_load_n=ea.model.normal_load_n).v_star_mps)


@pytest.mark.slow
def test_rigid_rig_uses_the_3_state_model_and_reports_growth_from_lock(tmp_path):
    """On a rigid rig tire 2's v* (3-state) is ~11.3 m/s, above the 10 m/s test: the simulated
    oscillation grows from the lock on, and the analysis says so instead of inventing a v*."""
    from rigreplay.models import load_rig, load_tire
    from rigreplay.replay.cli import main

    rig_file = tmp_path / "rigid.toml"
    rig_file.write_text((SAMPLES / "rig.toml").read_text().replace('suspension = "compliant"', 'suspension = "rigid"'))
    log = tmp_path / "rigid.blf"
    assert main(["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(rig_file), "-o", str(log),
                 "--seed", "3"]) == 0
    rec = open_recording(log)
    tire, rig = load_tire(SAMPLES / "tires/tire2.toml"), load_rig(rig_file)
    s = analyze(rec, tire, rig).events[0].summary()
    assert s.v_star_model_mps == pytest.approx(crossings(tire, rig, model=3, normal_load_n=s.normal_load_n).v_star_mps)
    assert s.v_star_model_mps > s.v_lock_mps
    assert s.v_star_measured_mps is None and "grows from the lock on" in s.v_star_measured_note
    assert s.v_star_measured_status == "above" and s.v_star_measured_bound_mps <= s.v_lock_mps
    assert s.peak_sigma_measured_per_s > 0.5
