"""The model's checks (replay/analysis/model_checks.py): each set-up mistake a lab makes in the
tire or rig file, made on the sample log, is named with the parameter and its size; the numbers
expected are the mistakes' own (a table doubled must come back as x0.50), not the code's; and the
right files raise none, on the sample logs and on the independent simulator's logs."""
from __future__ import annotations

import re
import tomllib

import pytest
import tomli_w

from rigreplay.replay.logs import LogOptions, analyze_log

from ..conftest import ROOT, SAMPLES

FOREIGN = ROOT.parent / "shared" / "foreign_logs"
LOG = SAMPLES / "tire2_v10.blf"


def _files(tmp_path, *, tire=None, rig=None):
    t = tomllib.loads((SAMPLES / "tires/tire2.toml").read_text())
    r = tomllib.loads((SAMPLES / "rig.toml").read_text())
    if tire:
        tire(t)
    if rig:
        rig(r)
    (tmp_path / "t.toml").write_text(tomli_w.dumps(t))
    (tmp_path / "r.toml").write_text(tomli_w.dumps(r))
    return tmp_path / "t.toml", tmp_path / "r.toml"


def _model_checks(tmp_path, **edits) -> dict[str, str]:
    tire, rig = _files(tmp_path, **edits)
    a = analyze_log(LOG, LogOptions(tire=tire, rig=rig))
    return {c.code: c.message for c in a.checks if c.code.startswith("model_")}


def _factor(text: str, before: str) -> float:
    return float(re.search(re.escape(before) + r" x([0-9.]+)", text).group(1))


def test_the_right_files_raise_no_model_check(tire2_analysis):
    assert [c.code for c in tire2_analysis.checks if c.code.startswith("model_")] == []


def test_a_doubled_sidewall_table_is_named_with_its_factor(tmp_path):
    def double(t):
        t["kt_table"]["tangent_nm_per_rad"] = [2 * x for x in t["kt_table"]["tangent_nm_per_rad"]]

    got = _model_checks(tmp_path, tire=double)
    assert abs(_factor(got["model_frequency"], "K_T") - 0.5) <= 0.03
    assert "K_T" in got["model_disagrees"] and "model_frequency" in got["model_disagrees"]


def test_friction_30_percent_low_is_named_by_the_drum(tmp_path):
    got = _model_checks(tmp_path, tire=lambda t: t.update(mu_s=0.7 * t["mu_s"], mu_c=0.7 * t["mu_c"]))
    assert abs(_factor(got["model_friction"], "mu_s and mu_c about") - 1 / 0.7) <= 0.07
    assert "mu_s and mu_c" in got["model_disagrees"]


def test_a_guessed_drum_mass_is_named_with_mu_as_the_alternative(tmp_path):
    got = _model_checks(tmp_path, rig=lambda r: r.update(drum_mass_kg=1.5 * r["drum_mass_kg"]))
    assert abs(_factor(got["model_friction"], "drum_mass_kg about") - 1 / 1.5) <= 0.04
    assert "model_disagrees" not in got  # v* does not depend on the drum's mass


def test_a_damping_three_times_too_high_is_named_as_c_t(tmp_path):
    got = _model_checks(tmp_path, tire=lambda t: t.update(ct_nms_per_rad=3 * t["ct_nms_per_rad"]))
    assert set(got) == {"model_disagrees"}
    assert 1 / 3 - 0.06 <= _factor(got["model_disagrees"], "C_T") <= 1 / 3 + 0.06


def test_strict_exits_4_on_a_model_check(tmp_path, capsys):
    from rigreplay.replay.cli import main

    tire, rig = _files(tmp_path, tire=lambda t: t.update(ct_nms_per_rad=3 * t["ct_nms_per_rad"]))
    assert main(["analyze", str(LOG), "--tire", str(tire), "--rig", str(rig), "--strict"]) == 4
    assert "[model_disagrees]" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif(not FOREIGN.exists(), reason="../shared/foreign_logs is not on this machine")
def test_the_independent_simulators_logs_with_their_own_files_raise_none():
    quiet = {}
    for log in sorted(FOREIGN.glob("*.blf")):
        n = log.stem
        a = analyze_log(log, LogOptions(dbc=FOREIGN / "daq_rig.dbc", channels=FOREIGN / "channels.toml",
                                        tire=FOREIGN / f"{n}.tire.toml", rig=FOREIGN / f"{n}.rig.toml"))
        quiet[n] = [c.message for c in a.checks if c.code.startswith("model_") or c.code == "ring_hub_swapped"]
    assert quiet and all(v == [] for v in quiet.values()), quiet


def test_the_growth_rates_are_compared_over_the_whole_event(tmp_path, tire2_analysis):
    """sigma measured against the model's at every window's speed: small with the right files (a
    tenth of the model's own swing of sigma over the event), and far larger with C_T x3."""
    import numpy as np

    (right,) = tire2_analysis.summary().events
    ea = tire2_analysis.events[0]
    swing = float(np.ptp(ea.modes.sigma(ea.growth.v_mps)))
    assert right.sigma_rms_difference_per_s < 0.1 * swing
    tire, rig = _files(tmp_path, tire=lambda t: t.update(ct_nms_per_rad=3 * t["ct_nms_per_rad"]))
    (wrong,) = analyze_log(LOG, LogOptions(tire=tire, rig=rig)).summary().events
    assert wrong.sigma_rms_difference_per_s > 5 * right.sigma_rms_difference_per_s
