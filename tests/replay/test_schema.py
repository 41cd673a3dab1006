"""The JSON that programs parse (issue #40, item 1): ``analyze --json`` and ``batch --json``
validate against the schema file shipped beside the code (jsonschema, draft 2020-12), the file is
what the typed results say, and a batch prints for a log the very object ``analyze --json`` prints."""
from __future__ import annotations

import json
import shutil

import jsonschema
import pytest

from rigreplay.replay.cli import main
from rigreplay.replay.schema import SCHEMA_FILE, SCHEMA_VERSION, text

from ..conftest import SAMPLES

SCHEMA = json.loads(SCHEMA_FILE.read_text(encoding="utf-8"))


def validator(definition: str):
    """A validator of one definition of the schema file (every other definition beside it)."""
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    return jsonschema.Draft202012Validator({"$ref": f"#/$defs/{definition}", "$defs": SCHEMA["$defs"]})


def test_the_schema_file_is_what_the_typed_results_say():
    assert SCHEMA_FILE.read_text(encoding="utf-8") == text(), "run: python -m rigreplay.replay.schema"


@pytest.mark.parametrize("log", ["tire2_v10.blf", "tire2_truncated.blf", "tire1_v10.asc", "tire1_coastdown.log",
                                 "tire2_v10_protobuf.mcap"])
def test_analyze_json_validates(log, capsys):
    assert main(["analyze", str(SAMPLES / log), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    validator("LogResult").validate(doc)
    assert doc["schema_version"] == SCHEMA_VERSION


def test_a_wrong_field_fails_validation(capsys):
    """The schema is strict: a misspelt, missing or retyped field is an error (a parser's contract)."""
    assert main(["analyze", str(SAMPLES / "tire2_v10.blf"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    v = validator("LogResult")
    for broken in ({**doc, "extra": 1}, {k: x for k, x in doc.items() if k != "tire"},
                   {**doc, "events": [{**doc["events"][0], "v_star_measured_status": "fine"}]},
                   {**doc, "events": [{**doc["events"][0], "v_star_measured_ci_mps": [4.6]}]}):
        with pytest.raises(jsonschema.ValidationError):
            v.validate(broken)


@pytest.mark.slow
def test_batch_json_validates_and_carries_analyzes_object(tmp_path, capsys):
    logs = tmp_path / "logs"
    logs.mkdir()
    for name in ("tire2_v10.blf", "tire1_v10.asc"):
        for suffix in ("", ".manifest.json"):
            shutil.copy(SAMPLES / f"{name}{suffix}", logs / f"{name}{suffix}")
    for f in ("rig.dbc", "rig.toml", "tires/tire1.toml", "tires/tire2.toml"):
        (logs / f).parent.mkdir(exist_ok=True)
        shutil.copy(SAMPLES / f, logs / f)
    (logs / "broken.blf").write_bytes(b"LOGG" + bytes(300))
    rc = main(["batch", str(logs), "-o", str(tmp_path / "out"), "--json", "--no-progress", "--tables-only",
               "--workers", "1"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 2  # (the broken log)
    validator("BatchOutput").validate(doc)
    by_file = {d["file"]: d for d in doc["logs"]}
    assert by_file[str(logs / "broken.blf")]["status"] == "error"
    assert main(["analyze", str(logs / "tire2_v10.blf"), "--json"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert by_file[str(logs / "tire2_v10.blf")] == alone  # the same object, field for field


TIRE2, RIG = str(SAMPLES / "tires/tire2.toml"), str(SAMPLES / "rig.toml")


@pytest.mark.parametrize("definition, argv", [
    ("InspectOutput", ["inspect", str(SAMPLES / "tire2_v10.blf"), "--json"]),
    ("InspectOutput", ["inspect", str(SAMPLES / "tire2_v10.mcap"), "--json"]),
    ("BifurcationOutput", ["bifurcation", "--tire", TIRE2, "--rig", RIG, "--json"]),
    ("BifurcationOutput", ["bifurcation", "--tire", TIRE2, "--rig", RIG, "--json", "--sweep", "kt_nm_per_rad=4000:50000:3",
                           "--sweep", "kst_nm_per_rad=2000:60000:2"]),
    ("DesignOutput", ["design", "--tire", TIRE2, "--rig", RIG, "--target-v-star-mps", "3", "--vary", "kt_nm_per_rad",
                      "--json"]),
])
def test_every_commands_json_validates(definition, argv, capsys):
    """inspect, bifurcation (one load and a sweep) and design print what the schema file says
    (fit's: tests/replay/test_fit.py validates every .fit.json; live's: tests/replay/test_live.py)."""
    assert main(argv) == 0
    validator(definition).validate(json.loads(capsys.readouterr().out))


def test_a_proposed_map_is_in_inspects_json(tmp_path, capsys):
    m = tmp_path / "map.toml"
    assert main(["inspect", str(SAMPLES / "tire2_v10.blf"), "--propose-map", str(m), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    validator("InspectOutput").validate(doc)
    assert doc["proposal"]["map"] == str(m) and {r["role"] for r in doc["proposal"]["roles"]} >= {"ring_speed_radps"}
    with pytest.raises(jsonschema.ValidationError):  # the same document with a field the schema does not know
        validator("InspectOutput").validate({**doc, "proposal": {**doc["proposal"], "mapp": 1}})
