"""The lock and the rest from the hub's own speed (replay/analysis/hub_rest.py), on logs of the
independent generator (bench/indep_sim.py) whose truth holds the release (the hub handed to the
suspension): without a brake channel the apply, the lock and the rest are found as with one, and
the model alongside follows the ring; a toothed-wheel hub of 60 teeth (a tooth per sample is
tens of rad/s: it reads 0 in most samples while the hub still creeps) is found at rest at its
release, not where it first reads 0."""
from __future__ import annotations

import dataclasses
import json
import shutil
import sys

import pytest

from rigreplay.replay.logs import LogOptions, analyze_log

from ..conftest import ROOT, indep_cases

sys.path.insert(0, str(ROOT / "bench"))


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    import indep_sim as sim

    out = sim.write_shared(tmp_path_factory.mktemp("hub"))
    cases = {c.name: c for c in sim.matrix()}
    shared = indep_cases("i02_kt8000_exp50_ring2k", "l01_relax_kt10000")
    for name in ("i02_kt8000_exp50_ring2k", "l01_relax_kt10000"):
        for ext in sim.FILES:
            shutil.copyfile(shared / f"{name}{ext}", out / f"{name}{ext}")
    for name in ("i02_kt8000_exp50_ring2k", "i14_kt28000_exp150_lpf50"):
        c = cases[name]
        sim.write_case(dataclasses.replace(c, name=f"{name[:3]}_teeth60",
                                           sensors=dataclasses.replace(c.sensors, hub_teeth=60)), out)
    channels = (out / "channels.toml").read_text()
    (out / "nobrake.toml").write_text(channels[: channels.index("[roles.brake_torque_nm]")])
    return out


def _event(corpus, name, channels="channels.toml"):
    a = analyze_log(corpus / f"{name}.blf", LogOptions(dbc=corpus / "daq_rig.dbc", channels=corpus / channels,
                                                        tire=corpus / f"{name}.tire.toml",
                                                        rig=corpus / f"{name}.rig.toml"))
    return a.summary().events[0], json.loads((corpus / f"{name}.truth.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("name", ["i02_kt8000_exp50_ring2k", "l01_relax_kt10000"])
def test_without_a_brake_channel_the_event_is_found_as_with_one(corpus, name):
    with_brake, truth = _event(corpus, name)
    without, _ = _event(corpus, name, "nobrake.toml")
    assert abs(without.t_brake_s - truth["brake_time_s"]) < 0.02  # the apply, from the hub leaving the drum's speed
    assert abs(without.t_rest_s - with_brake.t_rest_s) < 0.005
    assert abs(without.t_rest_s - truth["lock_time_s"]) < 0.02
    # the model alongside as good as with the brake channel (the relaxation law's own misfit is 0.30)
    assert without.model_rms_error_ratio <= max(0.1, with_brake.model_rms_error_ratio + 0.03)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["i02_teeth60", "i14_teeth60"])
def test_a_60_tooth_hub_comes_to_rest_at_its_release(corpus, name):
    e, truth = _event(corpus, name)
    assert -0.01 < e.t_rest_s - truth["lock_time_s"] < 0.05
    assert e.model_rms_error_ratio <= 0.30
    assert e.v_star_measured_status == "measured"
    assert abs(e.v_star_measured_mps - truth["v_star_mps"]) <= max(0.25, 0.05 * truth["v_star_mps"])
