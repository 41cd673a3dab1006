"""Each consistency check (replay/analysis/checks.py), provoked by the mistake it is for, and
quiet on the sample log that has none."""
from __future__ import annotations

import dataclasses

import pytest

from rigreplay.replay.analysis.checks import run_checks

from ..conftest import ROOT, SAMPLES

FOREIGN = ROOT.parent / "shared" / "foreign_logs"


def codes(checks) -> dict[str, list]:
    out: dict[str, list] = {}
    for c in checks:
        out.setdefault(c.code, []).append(c)
    return out


def _recording(tmp_path, map_text: str):
    from rigreplay.decoders.recording import open_recording

    cmap = tmp_path / "map.toml"
    cmap.write_text(map_text)
    return open_recording(SAMPLES / "tire2_v10.blf", channels=cmap)


def test_the_sample_log_passes_every_check(tire2_analysis):
    assert tire2_analysis.checks == ()


def test_a_wrong_radius_in_the_tire_file(tire2_analysis):
    a = tire2_analysis
    got = codes(run_checks(a.recording, dataclasses.replace(a.tire, radius_m=0.35), a.rig, a.events))
    (c,) = got["rolling_radius"]
    assert "0.270" in c.message and "0.350" in c.message and "-22.9 %" in c.message  # 0.27 / 0.35 - 1


def test_a_km_h_drum_signal_read_as_m_s(tire2_analysis, tmp_path):
    a = tire2_analysis
    rec = _recording(tmp_path, '[roles.dyno_speed_mps]\nsources = [ { signal = "DrumEncoder.DrumSpeed", '
                               'unit = "m/s" } ]\n')
    got = codes(run_checks(rec, a.tire, a.rig, a.events))
    assert got["unit_contradicts_dbc"][0].role == "dyno_speed_mps" and "'km/h'" in got["unit_contradicts_dbc"][0].message
    (c,) = got["rolling_radius"]
    assert "km/h read as m/s" in c.message and c.role == "dyno_speed_mps" and "3.6" in c.message


def test_a_load_far_from_the_rig_file(tire2_analysis):
    a = tire2_analysis
    (c,) = codes(run_checks(a.recording, a.tire, dataclasses.replace(a.rig, normal_load_n=4000.0), a.events))[
        "load_far_from_rig"]
    assert c.role == "normal_load_n" and "4000 N" in c.message


def test_one_signal_for_two_roles(tire2_analysis, tmp_path):
    a = tire2_analysis
    rec = _recording(tmp_path, '[roles.ring_speed_radps]\nsources = [ { signal = "WheelEncoder.WheelSpeed" } ]\n')
    (c,) = codes(run_checks(rec, a.tire, a.rig, a.events))["one_signal_two_roles"]
    assert "wheel_speed_radps" in c.message and "ring_speed_radps" in c.message


@pytest.mark.slow
def test_a_ring_sampled_too_slowly(tmp_path):
    from rigreplay.replay.cli import main
    from rigreplay.replay.logs import analyze_log

    log = tmp_path / "slow.blf"
    assert main(["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
                 "-o", str(log), "--ring-rate-hz", "100", "--seed", "4", "--v0-mps", "7"]) == 0
    (c,) = codes(analyze_log(log).checks)["ring_rate_low"]
    assert "100 Hz" in c.message


@pytest.mark.skipif(not FOREIGN.exists(), reason="../shared/foreign_logs is not on this machine")
def test_ring_and_hub_saturated_at_the_dbc_range_while_rolling():
    """The foreign rig's ring and hub channels sit at +-300 rpm while the tire rolls above 8.5 m/s."""
    from rigreplay.replay.logs import LogOptions, analyze_log

    name = "f2_kt10000_lock60ms"
    a = analyze_log(FOREIGN / f"{name}.blf", LogOptions(dbc=FOREIGN / "daq_rig.dbc", channels=FOREIGN / "channels.toml",
                                                        tire=FOREIGN / f"{name}.tire.toml",
                                                        rig=FOREIGN / f"{name}.rig.toml"))
    sat = {c.role: c for c in codes(a.checks)["saturated"]}
    assert set(sat) == {"ring_speed_radps", "wheel_speed_radps"}
    assert "31.42" in sat["ring_speed_radps"].message  # 300 rpm in rad/s


@pytest.mark.slow
def test_strict_turns_a_warning_into_exit_code_4_and_json_carries_it(tmp_path, capsys):
    import json
    import tomllib

    import tomli_w

    from rigreplay.replay.cli import main

    doc = tomllib.loads((SAMPLES / "tires/tire2.toml").read_text())
    doc["radius_m"] = 0.35
    tire = tmp_path / "t.toml"
    tire.write_text(tomli_w.dumps(doc))
    log = str(SAMPLES / "tire2_v10.blf")
    assert main(["analyze", log, "--tire", str(tire), "--json"]) == 0
    warned = json.loads(capsys.readouterr().out)["warnings"]
    assert any(w["code"] == "rolling_radius" and "evidence" in w and w["evidence"] for w in warned)
    assert main(["analyze", log, "--tire", str(tire), "--strict"]) == 4
    assert "warning: [rolling_radius]" in capsys.readouterr().err
    assert main(["analyze", log, "--strict"]) == 0


@pytest.mark.slow
def test_a_ring_sensor_lagging_the_hub(tmp_path):
    """The simulator's ring sensor with 4 ms of latency: the cross-correlation while rolling finds it."""
    from rigreplay.replay.cli import main
    from rigreplay.replay.logs import analyze_log

    log = tmp_path / "late.blf"
    assert main(["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
                 "-o", str(log), "--ring-latency-ms", "4", "--seed", "4", "--v0-mps", "7"]) == 0
    import re

    (c,) = codes(analyze_log(log).checks)["ring_hub_latency"]
    lag_ms = float(re.search(r"by ([0-9.]+) ms", c.message).group(1))
    # 4 ms set on the ring, less the ~1 ms the hub's encoder speed (a mean over its 2 ms sample) lags itself
    assert c.role == "ring_speed_radps" and 2.5 <= lag_ms <= 4.5


def test_a_hub_saturated_while_rolling_is_not_read_as_a_wrong_radius(tire2_analysis):
    """The hub speed clipped at half its top rolling value (a plateau at its own extreme, no DBC
    range, as from an MCAP log): the saturation check flags it and the radius check does not use
    those samples, so it does not report a radius too large."""
    import numpy as np
    import polars as pl

    a = tire2_analysis
    rec = a.recording
    role = "wheel_speed_radps"
    cap = 0.5 * float(rec.frame[role].max())
    series = {**rec.series, role: rec.series[role].with_columns(pl.col("value").clip(upper_bound=cap))}
    channels = {**rec.channels, role: dataclasses.replace(rec.channels[role], limits_si=None)}
    clipped = dataclasses.replace(rec, frame=rec.frame.with_columns(pl.col(role).clip(upper_bound=cap)),
                                  series=series, channels=channels)
    got = codes(run_checks(clipped, a.tire, a.rig, a.events))
    assert [c.role for c in got["saturated"]] == [role]
    assert "rolling_radius" not in got
    # the same plateau where the check read every sample: the 11 % it no longer reports
    from rigreplay.replay.analysis import checks

    r = checks._rolling_mask  # the rows it reads, recomputed without the saturation mask
    mask = r(checks._Context(clipped, a.tire, a.rig, list(a.events), checks.CheckOptions(saturated_share=1.0)))
    v, w = clipped.frame["dyno_speed_mps"].to_numpy()[mask], clipped.frame[role].to_numpy()[mask]
    assert float(np.median(v / w)) / a.tire.radius_m - 1 > 0.03  # beyond the check's 3 %: it would have fired


def test_ring_and_hub_swapped_in_the_channel_map(tire2_analysis, tmp_path):
    """The hub sensor read as the ring and the ring as the hub: after the lock the "hub" oscillates
    1/0.57 x as much as the "ring", where the model's growth mode moves the hub 0.57 x the ring."""
    from rigreplay.replay.logs import LogOptions, analyze_log

    cmap = tmp_path / "swapped.toml"
    cmap.write_text('[roles.ring_speed_radps]\nsources = [ { signal = "WheelEncoder.WheelSpeed" } ]\n'
                    '[roles.wheel_speed_radps]\nsources = [ { signal = "RingSensor.RingSpeed" } ]\n')
    (c,) = codes(analyze_log(SAMPLES / "tire2_v10.blf", LogOptions(channels=cmap)).checks)["ring_hub_swapped"]
    assert "swapped" in c.message and c.role == "ring_speed_radps"
    assert "ring_hub_swapped" not in codes(tire2_analysis.checks)
