"""``rigreplay bifurcation`` as a user runs it: the printed numbers are the library's, errors are one line."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from rigreplay.models import crossings
from rigreplay.replay.cli import main

from ..conftest import SAMPLES

TIRE2, RIG = str(SAMPLES / "tires/tire2.toml"), str(SAMPLES / "rig.toml")


def run_json(capsys, *args):
    assert main(["bifurcation", "--tire", TIRE2, "--rig", RIG, "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_keys_and_values(capsys, tire2, rig):
    out = run_json(capsys)
    ref = crossings(tire2, rig)
    assert out["v_star_mps"] == pytest.approx(ref.v_star_mps)
    assert out["crossings_mps"] == pytest.approx(list(ref.crossings_mps))
    assert out["model_states"] == 5
    out3 = run_json(capsys, "--model", "3")
    assert out3["model_states"] == 3 and out3["v_star_mps"] > out["v_star_mps"]


def test_sweep_json(capsys, tire2, rig):
    out = run_json(capsys, "--sweep", "kt_nm_per_rad=4000:50000:3", "--sweep", "kst_nm_per_rad=2000:60000:2")
    sw = out["sweep"]
    assert sw["names"] == ["kt_nm_per_rad", "kst_nm_per_rad"]
    assert np.array(sw["v_star_mps"], float).shape == (3, 2)
    from rigreplay.models import with_value

    t, r = with_value(tire2, rig, "kt_nm_per_rad", 27000.0)
    t, r = with_value(t, r, "kst_nm_per_rad", 60000.0)
    assert sw["v_star_mps"][1][1] == pytest.approx(crossings(t, r).v_star_mps, abs=1e-6)


def test_text_output_names_units(capsys):
    assert main(["bifurcation", "--tire", TIRE2, "--rig", RIG]) == 0
    text = capsys.readouterr().out
    assert "v* = 4." in text and "m/s" in text and "Hz" in text


@pytest.mark.parametrize("args, needle", [
    (["--tire", "missing.toml", "--rig", RIG], "error: missing.toml: no such file"),
    (["--tire", TIRE2, "--rig", RIG, "--sweep", "colour=1:2:3"], "colour: not a parameter"),
])
def test_errors_are_one_line_and_exit_nonzero(args, needle):
    proc = subprocess.run([sys.executable, "-m", "rigreplay.replay.cli", "bifurcation", *args],
                          capture_output=True, text=True)
    assert proc.returncode == 1
    assert needle in proc.stderr and "Traceback" not in proc.stderr


def test_bad_sweep_syntax_is_a_usage_error():
    proc = subprocess.run([sys.executable, "-m", "rigreplay.replay.cli", "bifurcation", "--tire", TIRE2,
                           "--rig", RIG, "--sweep", "kt=1:2"], capture_output=True, text=True)
    assert proc.returncode == 1 and proc.stderr.startswith("error: ") and "NAME=LO:HI:N" in proc.stderr
