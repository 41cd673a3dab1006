"""Logs -> Recording: the roles in SI whatever the format, the mapping's errors, gaps marked."""
from __future__ import annotations

import json
import math

import numpy as np
import polars as pl
import pytest

from rigreplay.decoders.channels import MappingError, load_map
from rigreplay.decoders.align import align as _align
from rigreplay.decoders.align import GAP_FACTOR, steps
from rigreplay.decoders.recording import open_recording

from ..conftest import SAMPLES

ROLES = ["dyno_speed_mps", "wheel_speed_radps", "ring_speed_radps", "normal_load_n", "brake_torque_nm"]


@pytest.fixture(scope="module")
def blf():
    return open_recording(SAMPLES / "tire2_v10.blf")


@pytest.mark.parametrize("name", ["tire2_v10.mcap", "tire2_v10_protobuf.mcap", "tire2_v10_rawcan.mcap"])
def test_every_format_gives_the_same_recording(blf, name):
    """BLF through the DBC's km/h, rpm, kN vs MCAP fields already in SI (the simulator's samples):
    equal within the DBC's quantisation."""
    rec = open_recording(SAMPLES / name)
    assert rec.frame.height == blf.frame.height
    np.testing.assert_allclose(rec.frame["t_s"], blf.frame["t_s"], atol=2e-6)
    resolution = {"dyno_speed_mps": 0.01 / 3.6, "wheel_speed_radps": 0.02 * 2 * math.pi / 60,
                  "ring_speed_radps": 0.002, "normal_load_n": 1.0, "brake_torque_nm": 0.1}
    for role in ROLES:
        a, b = rec.frame[role].to_numpy(), blf.frame[role].to_numpy()
        ok = np.isfinite(a) & np.isfinite(b)
        assert ok.mean() > 0.99, role
        assert np.max(np.abs(a[ok] - b[ok])) <= resolution[role] * 0.51 + 1e-9, role
    assert rec.metadata["tire"] == "tire2"


def test_units_converted_to_si(blf):
    truth = json.loads((SAMPLES / "tire2_v10.blf.truth.json").read_text())
    start = blf.frame.filter(pl.col("t_s") < 1.9)  # spin-up: drum speed ramps to v0 = 10 m/s
    v = blf.frame.filter((pl.col("t_s") > 2.5) & (pl.col("t_s") < 3.0))
    assert v["dyno_speed_mps"].mean() == pytest.approx(10.0, abs=0.05)  # km/h in the log
    assert v["wheel_speed_radps"].mean() == pytest.approx(10.0 / truth["tire"]["radius_m"], rel=0.01)  # rpm in the log
    assert v["normal_load_n"].mean() == pytest.approx(truth["normal_load_n"], rel=0.01)  # kN in the log
    assert start.height > 0


def test_mapping_naming_a_missing_signal_lists_the_real_ones(tmp_path):
    m = tmp_path / "map.toml"
    m.write_text('[roles.ring_speed_radps]\nsources = [{ signal = "RingSensor.Speed" }]\n')
    with pytest.raises(MappingError) as info:
        open_recording(SAMPLES / "tire2_v10.blf", channels=m)
    text = str(info.value)
    assert "ring_speed_radps" in text and "RingSensor.Speed" in text and "RingSensor.RingSpeed" in text


def test_mapping_with_a_km_h_topic_is_converted(tmp_path):
    m = tmp_path / "map.toml"
    m.write_text('[roles.dyno_speed_mps]\nsources = [{ topic = "/rig/drum", field = "dyno_speed_mps", unit = "km/h" }]\n')
    rec = open_recording(SAMPLES / "tire2_v10.mcap", channels=m)
    ref = open_recording(SAMPLES / "tire2_v10.mcap")
    np.testing.assert_allclose(rec.frame["dyno_speed_mps"].to_numpy() * 3.6, ref.frame["dyno_speed_mps"].to_numpy())


@pytest.mark.parametrize("text, match", [
    ("[roles.drum]\nsources=[{signal='A.B'}]", "unknown role 'drum'"),
    ("[roles.dyno_speed_mps]\nsources=[{signal='A.B', unit='rpm'}]", "is a speed, but its unit 'rpm'"),
    ("[roles.dyno_speed_mps]\nsources=[{signal='A.B', unit='furlong/fortnight'}]", "not known"),
    ("[roles.dyno_speed_mps]\nsources=[{topic='/x', field='v'}]", "needs field and unit"),
    ("[roles.dyno_speed_mps]\nsources=[{signal='AB'}]", "Message.Signal"),
    ("roles = 3", "no \\[roles\\] table"),
    ("[roles", "not valid TOML"),
])
def test_malformed_mapping_says_what(tmp_path, text, match):
    m = tmp_path / "map.toml"
    m.write_text(text)
    with pytest.raises(MappingError, match=match):
        load_map(m)


@pytest.mark.parametrize("n", [3, 4, 5, 1000, 1001, 100_000])
def test_steps_finds_the_gaps_period_and_lost_samples_numpy_finds(n):
    t = np.cumsum(np.random.default_rng(n).exponential(1.0, n))  # irregular: many gaps and lost samples
    gap_idx, period, lost = steps(t)
    dt = np.diff(t)
    assert period == np.median(dt)
    np.testing.assert_array_equal(gap_idx, np.flatnonzero(dt > GAP_FACTOR * np.median(dt)))
    assert lost == int(np.sum((dt > 1.5 * period) & (dt <= GAP_FACTOR * period)))


def test_alignment_leaves_gaps_empty_and_reports_them():
    t = np.concatenate([np.arange(0, 1, 0.01), np.arange(1.5, 2, 0.01)])
    v = np.ones_like(t)
    tb = np.arange(0, 2, 0.001)
    out = _align(tb, t, v, steps(t)[0])
    assert np.all(np.isnan(out[(tb > 0.995) & (tb < 1.5)]))
    assert np.all(out[(tb < 0.98) | ((tb > 1.5) & (tb < 1.98))] == 1.0)


def test_dropped_frames_counted_and_truncated_log_keeps_its_part(blf):
    assert 0 < blf.dropped["ring_speed_radps"] < 0.01 * blf.frame.height  # 0.2 % dropped by the simulator
    cut = open_recording(SAMPLES / "tire2_truncated.blf")
    assert any("keeping the" in n for n in cut.notes)  # said as data on the recording, not as a warning
    assert 0.4 * blf.duration_s < cut.duration_s < blf.duration_s


def test_backwards_and_repeated_timestamps_are_sorted_and_warned(tmp_path):
    lines = (SAMPLES / "tire1_v10.log").read_text().splitlines()
    lines[100], lines[200] = lines[200], lines[100]
    lines.insert(300, lines[300])
    bad = tmp_path / "bad.log"
    bad.write_text("\n".join(lines) + "\n")
    (tmp_path / "rig.dbc").write_text((SAMPLES / "rig.dbc").read_text())
    rec = open_recording(bad)
    assert any("went backwards" in n for n in rec.notes)
    assert np.all(np.diff(rec.frame["t_s"].to_numpy()) > 0)


def test_can_log_without_dbc_says_how_to_give_one(tmp_path):
    log = tmp_path / "x.log"
    log.write_text((SAMPLES / "tire1_v10.log").read_text())
    with pytest.raises(Exception, match="needs a DBC: pass --dbc"):
        open_recording(log)
    assert open_recording(log, dbc=SAMPLES / "rig.dbc").frame.height > 1000
