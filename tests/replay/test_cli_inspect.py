"""``rigreplay inspect``: the inventory as text and JSON; ``--propose-map`` on three CAN layouts equals
the hand-written maps (the sample rig's default map, the foreign corpus's, and the independent
generator's, bench/indep_sim.py, which nobody tuned the proposal for); and then ``rigreplay analyze``
with the proposed map finds the braking event: from an unknown log + DBC to an analysis in two
commands. Compared semantically: role -> the first CAN signal of each TOML."""
from __future__ import annotations

import json
import sys
import tomllib

import pytest

from ..conftest import ROOT, SAMPLES, indep_cases

FOREIGN = ROOT.parent / "shared" / "foreign_logs"
needs_foreign = pytest.mark.skipif(not (FOREIGN / "channels.toml").exists(),
                                   reason="../shared/foreign_logs is not on this machine")
sys.path.insert(0, str(ROOT / "bench"))


def cli(argv, capsys) -> tuple[int, str, str]:
    from rigreplay.replay.cli import main

    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def roles_of(path) -> dict[str, str]:
    """role -> its first CAN signal (roles with none left out), as a map file says."""
    doc = tomllib.loads(path.read_text())
    return {role: spec["sources"][0]["signal"] for role, spec in doc["roles"].items()
            if spec["sources"] and "signal" in spec["sources"][0]}


def propose_map(log, dbc, out, capsys) -> tuple[dict[str, str], str]:
    from rigreplay.decoders.channels import load_map

    rc, text, err = cli(["inspect", str(log), *(["--dbc", str(dbc)] if dbc else []), "--propose-map", str(out)],
                        capsys)
    assert rc == 0, err
    load_map(out)  # a valid channel map
    return roles_of(out), text


def default_can_roles() -> dict[str, str]:
    return roles_of(ROOT / "decoders" / "default_channels.toml")


# ---------------------------------------------------------------- the inventory


def test_the_table_lists_ids_messages_and_signals(capsys):
    rc, out, _ = cli(["inspect", str(SAMPLES / "tire2_v10.blf")], capsys)
    assert rc == 0
    for text in ("0x100", "RingSensor", "RingSpeed", "rad/s", "0x18FF10F0 (ext)", "RigStatus", "DrumSpeed", "km/h",
                 "samples", "rate[Hz]", "at the range's limits", "rig.dbc"):
        assert text in out, text
    assert "wrote" not in out


def test_json_is_the_inventory(capsys):
    from rigreplay.decoders.inventory import inventory

    rc, out, _ = cli(["inspect", str(SAMPLES / "tire1_v10.asc"), "--json"], capsys)
    doc = json.loads(out)
    inv = inventory(SAMPLES / "tire1_v10.asc")
    assert rc == 0 and doc["family"] == "can" and doc["n_frames"] == inv.n_frames
    got = {(s["owner"], s["name"]): s for i in doc["can_ids"] for s in i["signals"]}
    for s in inv.signals():
        j = got[(s.owner, s.name)]
        assert "trace" not in j  # the decimated copies stay out
        assert (j["stats"]["n_samples"], j["stats"]["value_max"], j["dbc"]["unit"]) == (
            s.stats.n_samples, s.stats.value_max, s.dbc.unit)
    assert [i["message"] for i in doc["can_ids"]] == [i.message for i in inv.can_ids]


def test_json_with_a_proposal_and_an_mcap(tmp_path, capsys):
    rc, out, _ = cli(["inspect", str(SAMPLES / "tire2_v10.mcap"), "--json", "--propose-map",
                      str(tmp_path / "m.toml")], capsys)
    doc = json.loads(out)
    assert rc == 0 and doc["family"] == "mcap" and len(doc["topics"]) == 6
    roles = {r["role"]: r for r in doc["proposal"]["roles"]}
    assert roles["ring_speed_radps"]["chosen"]["owner"] == "/rig/ring" and roles["ring_speed_radps"]["confidence"] > 0.5
    # MCAP sources carry topic + field + unit: the sample rig's default map, MCAP side, again
    default = tomllib.loads((ROOT / "decoders" / "default_channels.toml").read_text())["roles"]
    mine = tomllib.loads((tmp_path / "m.toml").read_text())["roles"]
    for role, spec in default.items():
        assert mine[role]["sources"] == [s for s in spec["sources"] if "topic" in s], role


def test_a_log_that_is_not_there_is_one_line(capsys, tmp_path):
    rc, _, err = cli(["inspect", str(tmp_path / "nope.blf")], capsys)
    assert rc == 1 and err.startswith("error: ") and "nope.blf" in err and len(err.strip().splitlines()) == 1


def test_a_url_is_read_like_a_path(capsys):
    rc, out, _ = cli(["inspect", (SAMPLES / "tire1_v10.log").as_uri()], capsys)
    assert rc == 0 and "RingSensor" in out


# ---------------------------------------------------------------- the proposal, on three layouts


@pytest.mark.parametrize("log", ["tire2_v10.blf", "tire1_v10.asc"])
def test_the_sample_rig_gets_the_default_map(log, tmp_path, capsys):
    got, text = propose_map(SAMPLES / log, SAMPLES / "rig.dbc", tmp_path / "map.toml", capsys)
    assert got == default_can_roles()
    assert "confidence" in text and "next: rigreplay analyze" in text and f"--channels {tmp_path / 'map.toml'}" in text


def _foreign(names):
    return [pytest.param(n, marks=needs_foreign) for n in names]


@pytest.mark.parametrize("name", _foreign(["f3_kt14000_lock150ms", "f5_kt9000_ring500hz"]))
def test_the_foreign_corpus_gets_its_hand_written_map(name, tmp_path, capsys):
    got, _ = propose_map(FOREIGN / f"{name}.blf", FOREIGN / "daq_rig.dbc", tmp_path / "map.toml", capsys)
    assert got == roles_of(FOREIGN / "channels.toml")


@pytest.mark.slow
@needs_foreign
def test_every_foreign_log_gets_its_hand_written_map(tmp_path, capsys):
    want = roles_of(FOREIGN / "channels.toml")
    for log in sorted(FOREIGN.glob("*.blf")):
        assert propose_map(log, FOREIGN / "daq_rig.dbc", tmp_path / "map.toml", capsys)[0] == want, log.name


@pytest.fixture(scope="module")
def indep():
    """A case of the independent generator: ring and hub sampled at the same rate, 500 Hz, so the rate
    tells nothing (the slow test below takes all 15)."""
    return indep_cases("i06_kt25000_exp50_ring500")


@pytest.mark.slow
def test_the_independent_layout_gets_its_hand_written_map(indep, tmp_path, capsys):
    name = "i06_kt25000_exp50_ring500"
    got, text = propose_map(indep / f"{name}.blf", indep / "daq_rig.dbc", tmp_path / "map.toml", capsys)
    assert got == roles_of(indep / "channels.toml")
    assert "ring, not the hub" in " ".join(text.split())


@pytest.mark.slow
def test_every_independent_case_gets_its_hand_written_map(tmp_path, capsys):
    import indep_sim

    folder = indep_cases(*(c.name for c in indep_sim.matrix()))  # the benches' copy: made once, then cached
    for c in indep_sim.matrix():
        got, _ = propose_map(folder / f"{c.name}.blf", folder / "daq_rig.dbc", tmp_path / "map.toml", capsys)
        if c.name in PROPOSER_GAPS:  # a known gap, asserted as such (it fails here once it is closed)
            assert got != roles_of(folder / "channels.toml") and PROPOSER_GAPS[c.name] not in got, c.name
            continue
        assert got == roles_of(folder / "channels.toml"), c.name


# the estimators' large-amplitude case: its hub, kicked to the sensor's +-34 rad/s limit by an abrupt lock
# under 3600 N, swings like a ring; the proposer leaves it ambiguous (commented out) rather than guess
PROPOSER_GAPS = {"l08_large_fz3600_abrupt": "wheel_speed_radps"}


# ---------------------------------------------------------------- then the analysis, with the proposed map


def _two_commands(folder, name, tmp_path, capsys) -> dict:
    """inspect --propose-map, then analyze with that map: its one braking event."""
    propose_map(folder / f"{name}.blf", folder / "daq_rig.dbc", tmp_path / "map.toml", capsys)
    rc, out, err = cli(["analyze", str(folder / f"{name}.blf"), "--dbc", str(folder / "daq_rig.dbc"),
                        "--channels", str(tmp_path / "map.toml"), "--tire", str(folder / f"{name}.tire.toml"),
                        "--rig", str(folder / f"{name}.rig.toml"), "--json"], capsys)
    assert rc == 0, err
    events = json.loads(out)["events"]
    truth = json.loads((folder / f"{name}.truth.json").read_text())
    assert len(events) == 1 and abs(events[0]["t_rest_s"] - truth["lock_time_s"]) < 0.05  # where the hub came to rest
    return events[0]


@pytest.mark.slow
def test_two_commands_from_an_unknown_log_to_its_braking_event(indep, tmp_path, capsys):
    assert _two_commands(indep, "i06_kt25000_exp50_ring500", tmp_path, capsys)["v_star_measured_status"] == "measured"


@pytest.mark.slow
@needs_foreign
def test_two_commands_on_the_foreign_corpus(tmp_path, capsys):
    assert _two_commands(FOREIGN, "f2_kt10000_lock60ms", tmp_path, capsys)["v_star_measured_status"] == "measured"


# ---------------------------------------------------------------- units and ambiguity


def test_units_the_dbc_does_not_give_are_inferred(tmp_path, capsys):
    """The sample rig's DBC without its units: km/h, rpm, rad/s, kN, Nm, bar, rad from the data, written."""
    import re

    dbc = tmp_path / "bare.dbc"
    dbc.write_text(re.sub(r'\] "[^"]*"', '] ""', (SAMPLES / "rig.dbc").read_text()))
    got, _ = propose_map(SAMPLES / "tire2_v10.blf", dbc, tmp_path / "map.toml", capsys)
    assert got == default_can_roles()
    units = {r: s["sources"][0].get("unit") for r, s in tomllib.loads((tmp_path / "map.toml").read_text())["roles"]
             .items() if s["sources"]}
    assert units == {"dyno_speed_mps": "km/h", "wheel_speed_radps": "rpm", "ring_speed_radps": "rad/s",
                     "normal_load_n": "kN", "brake_torque_nm": "Nm", "brake_pressure_pa": "bar",
                     "ring_twist_rad": "rad", "test_phase": None}


def test_an_ambiguous_role_is_written_commented_out(tmp_path):
    from rigreplay.decoders.channels import load_map
    from rigreplay.decoders.propose import Candidate, Proposal, RoleProposal
    from rigreplay.replay.commands.inspect import map_text, write_map

    a = Candidate("A.Hub", "A", "Hub", False, 0.45, "drops at the lock", "rpm")
    b = Candidate("B.Ring", "B", "Ring", False, 0.40, "drops at the lock too")
    drum = Candidate("/rig/drum v", "/rig/drum", "v", True, 0.9, "a smooth fall", "m/s", sign=-1.0)
    proposal = Proposal((RoleProposal("wheel_speed_radps", a, 0.27, True, (a, b)),
                         RoleProposal("dyno_speed_mps", drum, 0.9, False, (drum,)),
                         RoleProposal("ring_twist_rad", None, 0.0, False)))
    text = map_text(proposal, tmp_path / "x.blf", None)
    write_map(tmp_path / "m.toml", text)
    cmap = load_map(tmp_path / "m.toml")
    assert "wheel_speed_radps" not in cmap.own_roles and "AMBIGUOUS" in text
    assert '# sources = [ { signal = "A.Hub", unit = "rpm" } ]' in text and '{ signal = "B.Ring" }' in text
    src = cmap.roles["dyno_speed_mps"][0]
    assert (src.topic, src.field, src.unit, src.sign) == ("/rig/drum", "v", "m/s", -1.0)
    assert cmap.roles["ring_twist_rad"] == ()  # optional and not found: not read
