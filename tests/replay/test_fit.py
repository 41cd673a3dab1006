"""``rigreplay fit`` on simulated logs with known parameters (the simulator's truth sidecar)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rigreplay.models import load_tire
from rigreplay.replay.cli import main

from ..conftest import SAMPLES
from .rrd_read import Rrd, rrd_verify

RIG = str(SAMPLES / "rig.toml")


def _fit(tmp_path, logs, tire, name="fitted", extra=()):
    out = tmp_path / f"{name}.toml"
    assert main(["fit", *map(str, logs), "--tire", str(tire), "--rig", RIG, "-o", str(out), *extra]) == 0
    return out, json.loads(out.with_suffix(".fit.json").read_text())


@pytest.mark.parametrize("log, tire", [("tire2_v10.blf", "tire2"), ("tire1_v10.asc", "tire1")])
def test_fit_recovers_the_simulated_parameters(tmp_path, log, tire):
    truth = json.loads((SAMPLES / f"{log}.truth.json").read_text())["tire"]
    out, info = _fit(tmp_path, [SAMPLES / log], SAMPLES / f"tires/{tire}.toml")
    assert info["mu_s"] == pytest.approx(truth["mu_s"], rel=0.02)
    assert info["mu_c"] == pytest.approx(truth["mu_c"], rel=0.02)
    assert info["ct_nms_per_rad"] == pytest.approx(truth["ct_nms_per_rad"], rel=0.15)
    fitted = load_tire(out)  # a tire file the other commands accept
    assert fitted.mu_s == pytest.approx(info["mu_s"], abs=1e-5) and fitted.name == f"{tire}-fitted"
    assert "+-" in out.read_text().splitlines()[1]  # uncertainties in the header


def test_refitting_a_fitted_files_own_simulation_reproduces_it(tmp_path):
    first, info = _fit(tmp_path, [SAMPLES / "tire2_v10.blf"], SAMPLES / "tires/tire2.toml", "first")
    log = tmp_path / "sim.blf"
    assert main(["simulate", "--tire", str(first), "--rig", RIG, "-o", str(log), "--seed", "11"]) == 0
    _, again = _fit(tmp_path, [log], first, "second")
    assert again["mu_s"] == pytest.approx(info["mu_s"], rel=0.02)
    assert again["mu_c"] == pytest.approx(info["mu_c"], rel=0.02)
    assert again["ct_nms_per_rad"] == pytest.approx(info["ct_nms_per_rad"], rel=0.15)


def test_fit_rrd_shows_the_fits_over_the_data(tmp_path):
    rrd_path = tmp_path / "fit.rrd"
    _fit(tmp_path, [SAMPLES / "tire2_v10.blf"], SAMPLES / "tires/tire2.toml", extra=["--rrd", str(rrd_path)])
    assert rrd_verify(rrd_path).returncode == 0
    rrd = Rrd(rrd_path)
    try:
        _, meas = rrd.series("/fit/event_0/drum_speed_mps/measured")
        _, fitted = rrd.series("/fit/event_0/drum_speed_mps/fitted")
        ok = meas > 0.3
        assert abs(meas[ok] - fitted[ok]).max() < 0.05
        _, tw = rrd.series("/fit/event_0/ring_twist_rad/measured")
        _, tw_fit = rrd.series("/fit/event_0/ring_twist_rad/fitted")
        assert tw.size > 300 and np.std(tw - tw_fit) < 0.1 * np.std(tw)  # the fitted modes follow the twist
    finally:
        rrd.close()


def test_no_braking_event_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "x.toml"
    assert main(["fit", str(SAMPLES / "tire1_coastdown.log"), "--tire", str(SAMPLES / "tires/tire1.toml"),
                 "--rig", RIG, "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no braking event" in err and not out.exists()


def test_no_usable_decay_is_a_clear_error(tmp_path, capsys):
    m = tmp_path / "map.toml"  # the twist mapped to a signal the log lacks: nothing to fit C_T to
    m.write_text('[roles.ring_twist_rad]\nsources = [{ signal = "RingSensor.Nope" }]\n')
    out = tmp_path / "x.toml"
    assert main(["fit", str(SAMPLES / "tire2_v10.blf"), "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", RIG,
                 "--channels", str(m), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "no usable decaying oscillation" in err and "ring_twist_rad" in err and not out.exists()
