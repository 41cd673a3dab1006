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
