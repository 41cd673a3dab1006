"""``rigreplay new tire|rig``: commented templates that load as they are (issue #38.8)."""
from __future__ import annotations

import dataclasses
import tomllib

from rigreplay.models import load_rig, load_tire
from rigreplay.models.params import Rig, Tire
from rigreplay.replay.cli import main


def test_the_templates_load_and_name_every_parameter(tmp_path, capsys):
    assert main(["new", "tire", str(tmp_path / "t.toml")]) == 0
    assert main(["new", "rig", str(tmp_path / "r.toml")]) == 0
    tire, rig = load_tire(tmp_path / "t.toml"), load_rig(tmp_path / "r.toml")
    t_doc, r_doc = (tomllib.loads((tmp_path / n).read_text()) for n in ("t.toml", "r.toml"))
    derived = {"source", "uncertainty", "kt_table", "kappa_per_m"}  # (kappa from kappa_rule; a table is optional)
    assert {f.name for f in dataclasses.fields(Tire)} - derived <= set(t_doc)
    assert {f.name for f in dataclasses.fields(Rig)} - {"source"} <= set(r_doc)
    text = (tmp_path / "t.toml").read_text()
    for key in t_doc:  # every key says what it is on its line
        line = next(x for x in text.splitlines() if x.startswith(key))
        assert "#" in line, key
    assert tire.radius_m > 0 and rig.drum_mass_kg > 0


def test_an_existing_file_is_never_overwritten(tmp_path, capsys):
    out = tmp_path / "mine.toml"
    out.write_text("name = 'kept'\n")
    assert main(["new", "tire", str(out)]) == 1
    assert "exists: not overwritten" in capsys.readouterr().err and out.read_text() == "name = 'kept'\n"


def test_from_a_log_the_radius_load_and_drum_mass_come_from_its_data(tmp_path, capsys):
    """The simulator's own truth (sample_logs/*.truth.json): radius 0.27 m, F_z 2100 N, M 400 kg;
    the drum-mass hint is M / mu, checked against M over the mean of the truth tire's Stribeck
    curve over the locked phase's speeds (the drum's deceleration is mu(v) F_z / M)."""
    import json

    import numpy as np

    from ..conftest import SAMPLES

    log = SAMPLES / "tire2_v10.blf"
    truth = json.loads((SAMPLES / "tire2_v10.blf.truth.json").read_text())
    assert main(["new", "tire", str(tmp_path / "t.toml"), "--from", str(log)]) == 0
    assert main(["new", "rig", str(tmp_path / "r.toml"), "--from", str(log)]) == 0
    out = capsys.readouterr().out
    tire, rig = load_tire(tmp_path / "t.toml"), load_rig(tmp_path / "r.toml")
    assert abs(tire.radius_m / truth["tire"]["radius_m"] - 1) < 0.005
    assert abs(rig.normal_load_n / truth["normal_load_n"] - 1) < 0.01
    t = truth["tire"]
    v = np.linspace(0.0, truth["events"][0]["v_lock_mps"], 400)
    mu_mean = float(np.mean(t["mu_c"] + (t["mu_s"] - t["mu_c"]) * np.exp(-np.abs(v / t["vs_mps"]) ** t["alpha"])))
    m_over_mu = float(out.split("M / mu = ")[1].split(" kg")[0])
    assert abs(m_over_mu * mu_mean / truth["rig"]["drum_mass_kg"] - 1) < 0.05
    assert "HINT" in (tmp_path / "r.toml").read_text() and "from tire2_v10.blf" in (tmp_path / "t.toml").read_text()
