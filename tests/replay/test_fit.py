"""``rigreplay fit`` on simulated logs with known parameters (the simulator's truth sidecar)."""
from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from rigreplay.models import load_rig, load_tire
from rigreplay.models.stability import tangent_kt_at
from rigreplay.replay.cli import main

from ..conftest import SAMPLES
from .rrd_read import Rrd, rrd_verify
from .test_schema import validator

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)

RIG = str(SAMPLES / "rig.toml")
NO_TWIST = "[roles.ring_twist_rad]\nsources = []  # the paper's rig measures no sidewall twist\n"


def _fit(tmp_path, logs, tire, name="fitted", extra=()):
    """The fit run, its .fit.json read back (and validated against the result schema's FitOutput)."""
    out = tmp_path / f"{name}.toml"
    assert main(["fit", *map(str, logs), "--tire", str(tire), "--rig", RIG, "-o", str(out), *extra]) == 0
    doc = json.loads(out.with_suffix(".fit.json").read_text())
    validator("FitOutput").validate(doc)
    return out, doc


def _off_tire(tmp_path, tire="tire2", *, mu=1.15, ct=1.8, kt=1.3):
    """The tire file with mu, C_T and the stiffness law off by these factors."""
    import tomli_w

    doc = tomllib.loads((SAMPLES / f"tires/{tire}.toml").read_text())
    doc["mu_s"] *= mu
    doc["mu_c"] *= mu
    doc["ct_nms_per_rad"] *= ct
    if "kt_table" in doc:
        doc["kt_table"]["tangent_nm_per_rad"] = [x * kt for x in doc["kt_table"]["tangent_nm_per_rad"]]
    else:
        doc["kt_nm_per_rad"] *= kt
    out = tmp_path / f"{tire}_off.toml"
    out.write_text(tomli_w.dumps(doc))
    return out


def _value(info, name):
    p = info["parameters"][name]
    assert p["state"] == "fitted", p
    return p["value"]


@pytest.mark.parametrize("log, tire", [("tire2_v10.blf", "tire2"), ("tire1_v10.asc", "tire1")])
def test_fit_without_a_twist_channel_recovers_the_simulated_parameters(tmp_path, log, tire):
    """From a tire file that is off (mu x1.15, C_T x1.8, stiffness x1.3), with the twist not
    mapped: mu within 2 %, C_T within 15 %, the effective K_T at lock within 10 % (the issue's
    targets), each truth inside its 95 % interval."""
    truth = json.loads((SAMPLES / f"{log}.truth.json").read_text())
    cmap = tmp_path / "no_twist.toml"
    cmap.write_text(NO_TWIST)
    out, info = _fit(tmp_path, [SAMPLES / log], _off_tire(tmp_path, tire), extra=["--channels", str(cmap)])
    t = truth["tire"]
    for name, rel in (("mu_s", 0.02), ("mu_c", 0.02), ("ct", 0.15)):
        want = t["ct_nms_per_rad" if name == "ct" else name]
        assert _value(info, name) == pytest.approx(want, rel=rel), name
        lo, hi = info["parameters"][name]["ci95"]
        assert lo <= want <= hi, (name, lo, hi, want)
    true_tire, rig = load_tire(SAMPLES / f"tires/{tire}.toml"), load_rig(RIG)
    v_lock = truth["events"][0]["v_lock_mps"]
    want_kt = tangent_kt_at(true_tire, rig, v_lock)
    assert tangent_kt_at(load_tire(out), rig, v_lock) == pytest.approx(want_kt, rel=0.10)
    assert info["kt_at_lock_nm_per_rad"] == pytest.approx(want_kt, rel=0.10)
    assert all(ev["channels"] == ["ring_speed_radps", "wheel_speed_radps"] for ev in info["torsion_per_event"])
    fitted = load_tire(out)  # a tire file the other commands accept, with its covariance
    assert fitted.mu_s == pytest.approx(_value(info, "mu_s"), abs=1e-5) and fitted.name.endswith("-fitted")
    assert fitted.uncertainty is not None and "mu_s" in fitted.uncertainty.parameters
    assert info["parameters"]["vs"]["state"] == "fixed" and info["parameters"]["alpha"]["state"] == "fixed"


def test_free_chooses_what_is_fitted_and_the_rest_is_kept(tmp_path):
    off = _off_tire(tmp_path, mu=1.0, kt=1.0)  # only C_T is off
    out, info = _fit(tmp_path, [SAMPLES / "tire2_v10.blf"], off, extra=["--free", "ct"])
    states = {k: v["state"] for k, v in info["parameters"].items()}
    assert states == {"mu_s": "fixed", "mu_c": "fixed", "vs": "fixed", "alpha": "fixed", "ct": "fitted", "kt": "fixed"}
    assert _value(info, "ct") == pytest.approx(1.5, rel=0.15)
    doc = tomllib.loads(out.read_text())
    start = tomllib.loads(off.read_text())
    assert doc["mu_s"] == start["mu_s"] and doc["kt_table"] == start["kt_table"]
    assert doc["uncertainty"]["parameters"] == ["ct_nms_per_rad"]


def test_vs_and_alpha_are_fitted_only_where_the_drum_constrains_them(tmp_path, capsys):
    """A 10 -> 0 m/s drum deceleration does constrain the Stribeck shape somewhat; whatever the
    outcome, each of vs and alpha is either fitted (and then near the truth, 10 m/s and 0.75)
    or reported not identifiable with a reason — never silently wrong."""
    _, info = _fit(tmp_path, [SAMPLES / "tire2_v10.blf", SAMPLES / "tire2_two_events.blf"],
                   SAMPLES / "tires/tire2.toml", extra=["--free", "mu_s,mu_c,vs,alpha"])
    for name, truth in (("vs", 10.0), ("alpha", 0.75)):
        p = info["parameters"][name]
        if p["state"] == "fitted":
            assert p["ci95"][0] <= truth <= p["ci95"][1], p
        else:
            assert p["state"] == "not_identifiable" and "does not constrain" in p["reason"]
    assert _value(info, "mu_s") == pytest.approx(1.0, rel=0.02)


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
        _, w = rrd.series("/fit/event_0/ring_speed_radps/measured")
        _, w_fit = rrd.series("/fit/event_0/ring_speed_radps/fitted")
        assert w.size > 300 and np.std(w - w_fit) < 0.1 * np.std(w)  # the fitted model follows the ring
    finally:
        rrd.close()


def test_no_braking_event_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "x.toml"
    assert main(["fit", str(SAMPLES / "tire1_coastdown.log"), "--tire", str(SAMPLES / "tires/tire1.toml"),
                 "--rig", RIG, "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no braking event" in err and not out.exists()


def test_unknown_free_parameter_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "x.toml"
    assert main(["fit", str(SAMPLES / "tire2_v10.blf"), "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", RIG,
                 "-o", str(out), "--free", "mu_s,kst"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "kst" in err and "choose from" in err and not out.exists()


def test_a_guessed_drum_mass_is_said_and_the_bristle_stiffness_is_named_with_its_effect(tmp_path):
    """The drum sees mu F_z / M only: with the rig file's drum mass x1.5 the fitted mu is x1.5 too
    and the model's v* leaves the measured one - the fit says it moved AWAY (issue #36, item 3).
    sigma0 is the tire file's: the line naming it gives the K_T at lock that a fit from a tire
    file with sigma0 x2 gets (another route: the whole fit, friction included)."""
    import tomli_w

    doc = tomllib.loads((SAMPLES / "rig.toml").read_text())
    doc["drum_mass_kg"] *= 1.5
    heavy = tmp_path / "heavy_rig.toml"
    heavy.write_text(tomli_w.dumps(doc))
    out = tmp_path / "f.toml"
    assert main(["fit", str(SAMPLES / "tire2_v10.blf"), "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(heavy),
                 "-o", str(out)]) == 0
    info = json.loads(out.with_suffix(".fit.json").read_text())
    assert _value(info, "mu_c") == pytest.approx(1.5 * load_tire(SAMPLES / "tires/tire2.toml").mu_c, rel=0.03)
    assert any(s["moved_away_from_measured"] for s in info["v_star_shifts"])
    said = " ".join(info["assumptions"])
    assert "drum_mass_kg" in said and "sigma0_per_m" in said
    import re

    kt_after = float(re.search(r"K_T at lock \d+ -> (\d+) N m/rad", said).group(1))
    tire = tomllib.loads((SAMPLES / "tires/tire2.toml").read_text())
    tire["sigma0_per_m"] *= 2
    stiff = tmp_path / "stiff.toml"
    stiff.write_text(tomli_w.dumps(tire))
    from rigreplay.replay.fit import fit_logs

    direct = fit_logs([SAMPLES / "tire2_v10.blf"], load_tire(stiff), load_rig(heavy))
    assert kt_after == pytest.approx(direct.kt_at_lock_nm_per_rad, rel=0.01)
