"""Measured means measured, at any amplitude: logs of the independent generator (bench/indep_sim.py,
its own solver, lock and Jacobian) whose oscillation is large next to the slip speed, or whose soft
bristles let the amplitude act on the growth rate. v* measured within max(0.25 m/s, 5 %) of the
generator's truth with an interval that holds it, from the data (method: the linear growth rate);
the tire file's model refitted to the amplitude is reported beside it as the model's, never in its
place."""
from __future__ import annotations

import json
import sys

import pytest

from rigreplay.replay.analysis.result import Method, Status
from rigreplay.replay.logs import LogOptions, analyze_log

from ..conftest import ROOT, indep_cases

sys.path.insert(0, str(ROOT / "bench"))

CASES = ["l07_soft_bristle_s0_100", "l08_large_fz3600_abrupt"]


@pytest.fixture(scope="module")
def corpus():
    return indep_cases(*CASES)


@pytest.mark.slow
@pytest.mark.parametrize("name", CASES)
def test_v_star_of_a_large_oscillation_is_measured_from_the_data(corpus, name):
    truth = json.loads((corpus / f"{name}.truth.json").read_text())["v_star_mps"]
    a = analyze_log(corpus / f"{name}.blf", LogOptions(dbc=corpus / "daq_rig.dbc", channels=corpus / "channels.toml",
                                                       tire=corpus / f"{name}.tire.toml",
                                                       rig=corpus / f"{name}.rig.toml"))
    (e,) = a.summary().events
    assert e.v_star_measured_status == Status.MEASURED and e.v_star_measured_method == Method.LINEAR
    assert abs(e.v_star_measured_mps - truth) <= max(0.25, 0.05 * truth)
    lo, hi = e.v_star_measured_ci_mps
    assert lo <= truth <= hi
    if name.startswith("l08"):  # the model refitted to the whole amplitude: beside, and not the measured value
        assert e.v_star_model_fitted_mps is not None and e.v_star_model_fitted_mps != e.v_star_measured_mps
        assert "the model's value, not a measurement" in e.v_star_measured_note
    if name.startswith("l07"):  # the amplitude's own effect resolved by the data (the describing-function term)
        assert a.events[0].estimate.fit.amplitude_powers == (1,)
