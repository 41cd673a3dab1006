"""``rigreplay bifurcation`` as a user runs it: the printed numbers are the library's, errors are one line."""
from __future__ import annotations

import json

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
def test_errors_are_one_line_and_exit_nonzero(args, needle, capsys):
    assert main(["bifurcation", *args]) == 1
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_bad_sweep_syntax_is_a_usage_error(capsys):
    assert main(["bifurcation", "--tire", TIRE2, "--rig", RIG, "--sweep", "kt=1:2"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "NAME=LO:HI:N" in err


def test_a_plane_prints_its_second_axis_as_column_headers(capsys):
    assert main(["bifurcation", "--tire", TIRE2, "--rig", RIG, "--sweep", "kt_nm_per_rad=4000:40000:4",
                 "--sweep", "kst_nm_per_rad=2000:60000:5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = lines[2].split()
    assert [float(x) for x in header] == [2000.0, 16500.0, 31000.0, 45500.0, 60000.0]
    rows = [ln.split() for ln in lines[3:]]
    assert [float(r[0]) for r in rows] == [4000.0, 16000.0, 28000.0, 40000.0]
    assert all(len(r) == 6 for r in rows)


@pytest.mark.slow
def test_png_and_rrd_draw_the_plane(tmp_path, capsys):
    import io

    from PIL import Image

    from rigreplay.models import load_rig, load_tire, sweep

    from .rrd_read import Rrd, rrd_verify

    png, rrd = tmp_path / "p.png", tmp_path / "p.rrd"
    assert main(["bifurcation", "--tire", TIRE2, "--rig", RIG, "--sweep", "kt_nm_per_rad=4000:40000:6",
                 "--sweep", "kst_nm_per_rad=2000:60000:7", "--png", str(png), "--rrd", str(rrd)]) == 0
    assert Image.open(io.BytesIO(png.read_bytes())).size[0] >= 1200  # readable on a laptop (issue: >= 1200 px)
    assert rrd_verify(rrd).returncode == 0
    want = sweep(load_tire(TIRE2), load_rig(RIG), {"kt_nm_per_rad": np.linspace(4000, 40000, 6),
                                                   "kst_nm_per_rad": np.linspace(2000, 60000, 7)}).v_star_mps
    r = Rrd(rrd)
    try:
        got = r.tensor("/bifurcation/v_star_mps")
        np.testing.assert_allclose(got, np.nan_to_num(want), rtol=1e-6)
    finally:
        r.close()
    assert main(["bifurcation", "--tire", TIRE2, "--rig", RIG, "--sweep", "kt_nm_per_rad=4000:40000:3",
                 "--sweep", "kst_nm_per_rad=2000:60000:3", "--sweep", "ct_nms_per_rad=1:2:2",
                 "--png", str(png)]) == 1
    assert "one or two swept axes" in capsys.readouterr().err
