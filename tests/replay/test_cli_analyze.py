"""``rigreplay analyze`` as a user runs it."""
from __future__ import annotations

import json
import shutil

import pytest

from rigreplay.replay.cli import main

from ..conftest import SAMPLES


def test_json_has_the_documented_keys(capsys):
    assert main(["analyze", str(SAMPLES / "tire2_v10.blf"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["tire"] == "tire2" and len(out["events"]) == 1
    e = out["events"][0]
    for key in ("t_lock_s", "v_star_measured_mps", "v_star_measured_ci_mps", "v_star_model_mps",
                "peak_sigma_measured_per_s", "peak_sigma_model_per_s"):
        assert key in e
    truth = json.loads((SAMPLES / "tire2_v10.blf.truth.json").read_text())
    assert e["v_star_model_mps"] == pytest.approx(truth["v_star_mps"], abs=0.05)


def test_tire1_prints_null_measured(capsys):
    assert main(["analyze", str(SAMPLES / "tire1_v10.log"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["events"][0]["v_star_measured_mps"] is None


def test_no_event_is_not_an_error(capsys):
    assert main(["analyze", str(SAMPLES / "tire1_coastdown.log")]) == 0
    assert "no braking event" in capsys.readouterr().out


def test_every_named_file_that_is_missing_is_said_at_once(tmp_path, capsys):
    log = tmp_path / "gone.blf"
    assert main(["analyze", str(log), "--dbc", str(tmp_path / "a.dbc"), "--tire", str(SAMPLES / "tires/tire2.toml"),
                 "--rig", str(tmp_path / "r.toml")]) == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == (f"error: {log}: 3 files named do not exist: the log {log}; --dbc {tmp_path / 'a.dbc'}; "
                    f"--rig {tmp_path / 'r.toml'}")


def test_parameters_from_flags_when_the_log_has_no_metadata(tmp_path, capsys):
    log = tmp_path / "t.blf"
    shutil.copy(SAMPLES / "tire2_v10.blf", log)
    args = ["analyze", str(log), "--dbc", str(SAMPLES / "rig.dbc"), "--json"]
    assert main(args) == 1
    err = capsys.readouterr().err  # both missing files at once (issue 38.8), not one round trip each
    assert "needs tire parameters (--tire FILE.toml) and rig parameters (--rig FILE.toml)" in err
    assert main(args + ["--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml")]) == 0
    assert json.loads(capsys.readouterr().out)["events"][0]["v_star_model_mps"] > 4
