"""The rig simulator's logs, read back with other people's readers (python-can, cantools, mcap)."""
from __future__ import annotations

import json
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from rigreplay.decoders.formats import can_write_suffixes
from mcap.reader import make_reader

from rigreplay.models.rigtest import RigTestPlan, run_test
from rigreplay.replay.atomic import atomic_path
from rigreplay.replay.simulator import sensors
from rigreplay.replay.simulator.can_log import CAN_LAYOUT, LOG_START_EPOCH_S
from rigreplay.replay.simulator.recording import join_tests, write_recording

from ..conftest import SAMPLES

PLAN = RigTestPlan(v0_mps=6.0, spin_up_s=1.0, settle_s=0.5, tail_s=0.3)


@pytest.fixture(scope="module")
def expected(tire2, rig):
    truth, _ = join_tests([run_test(tire2, rig, PLAN)])
    return sensors.sample(truth, seed=11)


def write(tmp_path, tire2, rig, name, **kw):
    out = tmp_path / name
    write_recording(out, tire2, rig, tire_file=SAMPLES / "tires/tire2.toml", rig_file=SAMPLES / "rig.toml",
                    plans=[PLAN], seed=11, test_id=7, **kw)
    return out


def decode_can(path, db):
    """{message name: (t_s, {signal: values})} with python-can's reader and cantools' decoder."""
    rows: dict[str, list] = {}
    with can.LogReader(str(path)) as log:  # (python-can's MF4 reader keeps its file open until closed)
        reader = list(log)
    t0 = reader[0].timestamp  # ASC is relative to its first frame, BLF/candump absolute: compare from the first
    for msg in reader:
        m = db.get_message_by_frame_id(msg.arbitration_id)
        rows.setdefault(m.name, []).append((msg.timestamp - t0, db.decode_message(msg.arbitration_id, msg.data, decode_choices=False)))
    return {name: (np.array([t for t, _ in r]), {s: np.array([d[s] for _, d in r]) for s in r[0][1]}) for name, r in rows.items()
            if name != "RigStatus"}


@pytest.mark.parametrize("suffix", sorted(can_write_suffixes()))  # every format the simulator offers
def test_can_logs_round_trip_through_python_can_and_cantools(tmp_path, tire2, rig, expected, suffix):
    out = write(tmp_path, tire2, rig, f"t{suffix}")
    db = cantools.database.load_file(str(tmp_path / "rig.dbc"))
    got = decode_can(out, db)
    for sensor, (msg_name, signals) in CAN_LAYOUT.items():
        t, values = got[msg_name]
        ref = expected[sensor]
        assert t.size == ref["t_s"].size
        first = min(x["t_s"][0] for x in expected.values())
        np.testing.assert_allclose(t, ref["t_s"] - first, atol=2e-6)  # the formats keep >= 1 us
        for sig, (col, factor) in signals.items():
            scale = db.get_message_by_name(msg_name).get_signal_by_name(sig).scale
            np.testing.assert_allclose(values[sig], ref[col] * factor, atol=0.51 * scale)
    manifest = json.loads((tmp_path / f"t{suffix}.manifest.json").read_text())
    assert manifest["tire"] == "tire2" and manifest["test_id"] == "T0007" and manifest["dbc"] == "rig.dbc"
    assert (tmp_path / manifest["tire_file"]).resolve() == (SAMPLES / "tires/tire2.toml").resolve()


def mcap_messages(path, factories):
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=factories)
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    return out, meta


class _JsonDecoderFactory:
    """The test's own JSON decoder, plugged in the way mcap plugs in every encoding."""

    def decoder_for(self, message_encoding, schema):
        return (lambda data: json.loads(data)) if message_encoding == "json" else None


@pytest.mark.parametrize("enc", ["json", "protobuf"])
def test_mcap_json_and_protobuf_round_trip(tmp_path, tire2, rig, expected, enc):
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

    out = write(tmp_path, tire2, rig, f"t_{enc}.mcap", mcap_encoding=enc)
    factory = _JsonDecoderFactory() if enc == "json" else ProtobufDecoderFactory()
    msgs, meta = mcap_messages(out, [factory])
    assert meta["rigreplay.test"]["tire"] == "tire2" and meta["rigreplay.test"]["test_id"] == "T0007"
    for sensor, table in expected.items():
        rows = msgs[f"/rig/{sensor}"]
        t = np.array([ns for ns, _ in rows]) / 1e9 - LOG_START_EPOCH_S
        np.testing.assert_allclose(t, table["t_s"], atol=1e-6)
        for col in table:
            if col != "t_s":
                v = np.array([(d[col] if enc == "json" else getattr(d, col)) for _, d in rows])
                np.testing.assert_allclose(v, table[col], rtol=1e-12, atol=1e-12)


def test_mcap_raw_can_round_trip_through_ros2_decoder(tmp_path, tire2, rig, expected):
    from mcap_ros2.decoder import DecoderFactory

    out = write(tmp_path, tire2, rig, "t_can.mcap", mcap_encoding="can")
    msgs, meta = mcap_messages(out, [DecoderFactory()])
    assert meta["rigreplay.test"]["dbc"] == "rig.dbc"
    db = cantools.database.load_file(str(tmp_path / "rig.dbc"))
    ring = [(ns, m) for ns, m in msgs["/can/frames"] if m.id == 0x100]
    assert len(ring) == expected["ring"]["t_s"].size
    speed = np.array([db.decode_message(0x100, bytes(m.data)[: m.dlc])["RingSpeed"] for _, m in ring])
    np.testing.assert_allclose(speed, expected["ring"]["ring_speed_radps"], atol=0.51 * 0.002)
    status = [m for _, m in msgs["/can/frames"] if m.is_extended]
    assert status and all(m.id == 0x18FF10F0 for m in status)


@pytest.mark.slow
def test_truth_sidecar_agrees_with_bifurcation_cli(capsys):
    from rigreplay.replay.cli import main

    for log in ("tire2_v10.blf", "tire1_v10.asc"):
        truth = json.loads((SAMPLES / f"{log}.truth.json").read_text())
        meta = truth["metadata"]
        capsys.readouterr()
        assert main(["bifurcation", "--json", "--tire", str(SAMPLES / meta["tire_file"]), "--rig",
                     str(SAMPLES / meta["rig_file"]), "--load-n", str(truth["normal_load_n"])]) == 0
        out = json.loads(capsys.readouterr().out)
        assert truth["v_star_mps"] == pytest.approx(out["v_star_mps"], abs=1e-9)
        assert truth["crossings_mps"] == pytest.approx(out["crossings_mps"], abs=1e-9)


def ring_amplitude_by_drum_speed(log, bands):
    """Half the peak-to-peak of the decoded ring speed after lock, in drum-speed bands."""
    db = cantools.database.load_file(str(SAMPLES / "rig.dbc"))
    truth = json.loads((SAMPLES / f"{log}.truth.json").read_text())
    got = decode_can(SAMPLES / log, db)
    t_ring, ring = got["RingSensor"][0], got["RingSensor"][1]["RingSpeed"]
    t_drum, drum = got["DrumEncoder"][0], got["DrumEncoder"][1]["DrumSpeed"] / 3.6
    ev = truth["events"][0]
    t_ring, t_drum = t_ring + truth["first_sample_s"], t_drum + truth["first_sample_s"]
    v = np.interp(t_ring, t_drum, drum)
    after = (t_ring > ev["t_lock_s"] + 0.2) & (t_ring < ev["t_rest_s"])
    sel = [after & (v <= hi) & (v > lo) for hi, lo in bands]
    assert all(s.sum() > 20 for s in sel), "each band must hold samples"
    return [np.ptp(ring[s]) / 2 for s in sel], truth["v_star_mps"]


def test_tire2_log_decays_then_grows_below_v_star_like_figure_10():
    bands = [(9.0, 8.0), (5.5, 4.0), (1.0, 0.3)]
    amp, v_star = ring_amplitude_by_drum_speed("tire2_v10.blf", bands)
    assert 4.0 < v_star < 5.0
    assert amp[1] < 0.65 * amp[0]  # decays while the drum is above v* (1.3 -> 0.7 rad/s here)
    assert amp[2] > 2.5 * amp[1]  # grows once the drum is below v* (-> 2.3 rad/s)


def test_tire1_log_decays_and_stays_decayed():
    bands = [(9.0, 8.0), (6.0, 4.0), (3.0, 1.5), (1.5, 0.7)]
    amp, _ = ring_amplitude_by_drum_speed("tire1_v10.asc", bands)
    assert amp[1] < 0.5 * amp[0] and amp[2] < amp[1] and amp[3] < amp[1]


def test_sample_logs_cover_the_issue():
    truth = {p.name[: -len(".truth.json")]: json.loads(p.read_text()) for p in SAMPLES.glob("*.truth.json")}
    assert len(truth["tire2_two_events.blf"]["events"]) == 2
    assert truth["tire1_coastdown.log"]["events"] == []
    full, cut = (SAMPLES / "tire2_v10.blf").stat().st_size, (SAMPLES / "tire2_truncated.blf").stat().st_size
    assert cut < full
    assert sum(p.stat().st_size for p in SAMPLES.rglob("*") if p.is_file()) < 20 * 2**20
    assert all(ev["brake_held"] for t in truth.values() for ev in t["events"])


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    final = tmp_path / "out.blf"
    with pytest.raises(RuntimeError), atomic_path(final) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("writer died")
    assert not final.exists() and list(tmp_path.iterdir()) == []


# --- sensor variants (SensorOptions): each changes only its own channel ---------------------------

def _synthetic(duration_s, *, ring=None, hub=None, rate_hz=2000.0):
    """A truth whose ring and hub speeds are the functions given (of t), everything else at rest."""
    from rigreplay.models import kernel as k
    from rigreplay.models.rigtest import RigTestTruth

    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    y = np.zeros((t.size, 6))
    y[:, k.W_R] = 0.0 if ring is None else ring(t)
    y[:, k.W_W] = 0.0 if hub is None else hub(t)
    y[:, k.V] = 5.0
    return RigTestTruth(t, y, np.zeros(t.size, np.int8), np.zeros(t.size), 2100.0, 0.0, None, None, None, None, True)


@pytest.fixture(scope="module")
def truth6(tire2, rig):
    return join_tests([run_test(tire2, rig, PLAN)])[0]


@pytest.mark.parametrize("opts,changed", [
    (dict(speed_range_radps=15.0), {"ring", "wheel"}), (dict(load_ripple_n=10.0), {"load"}),
    (dict(hub_teeth_per_rev=100), {"wheel"}), (dict(ring_lowpass_hz=60.0, ring_latency_s=0.002), {"ring"}),
])
def test_each_sensor_variant_changes_only_its_own_channel(truth6, expected, opts, changed):
    got = sensors.sample(truth6, seed=11, options=sensors.SensorOptions(**opts))
    same = {s for s in got if all(np.array_equal(got[s][c], expected[s][c]) for c in got[s])}
    assert set(got) - same == changed


def test_a_saturated_speed_channel_never_exceeds_the_range_even_through_the_dbc(tmp_path, tire2, rig, truth6):
    opts = sensors.SensorOptions(speed_range_radps=15.0)  # the tire rolls at 22 rad/s from 6 m/s
    got = sensors.sample(truth6, seed=11, options=opts)
    for sensor, col in (("ring", "ring_speed_radps"), ("wheel", "wheel_speed_radps")):
        x = got[sensor][col]
        assert np.abs(x).max() <= 15.0 * (1 + 1e-12) and np.abs(x).max() > 14.99  # saturated, at the top step
        assert np.mean(x == x.max()) > 0.2  # for the whole roll
    out = write(tmp_path, tire2, rig, "sat.blf", sensor_options=opts)
    dbc = json.loads((tmp_path / "sat.blf.manifest.json").read_text())["dbc"]
    assert dbc != "rig.dbc" and not (tmp_path / "rig.dbc").exists()  # the log's own DBC declares the range
    db = cantools.database.load_file(str(tmp_path / dbc))
    assert db.get_message_by_name("RingSensor").get_signal_by_name("RingSpeed").maximum == 15.0
    dec = decode_can(out, db)
    assert np.abs(dec["RingSensor"][1]["RingSpeed"]).max() == pytest.approx(15.0, rel=1e-12)  # its top, not past it
    assert 14.99 < np.abs(dec["WheelEncoder"][1]["WheelSpeed"] * 2 * np.pi / 60).max() <= 15.0
    assert json.loads((tmp_path / "sat.blf.truth.json").read_text())["sensor_options"]["speed_range_radps"] == 15.0


@pytest.mark.parametrize("corner_hz,latency_s", [(50.0, 0.0), (50.0, 0.004), (None, 0.003)])
def test_ring_low_pass_and_latency_lag_a_sine_by_the_analytic_phase(corner_hz, latency_s):
    f, amp = 20.0, 5.0
    truth = _synthetic(2.0, ring=lambda t: amp * np.sin(2 * np.pi * f * t))
    opts = sensors.SensorOptions(ring_lowpass_hz=corner_hz, ring_latency_s=latency_s, ring_noise_scale=0.0)
    ring = sensors.sample(truth, seed=3, options=opts)["ring"]
    s = ring["t_s"] > 0.2  # the filter's start-up has died away
    t, x = ring["t_s"][s], ring["ring_speed_radps"][s] - 0.01  # less the sensor's bias
    (a, b), *_ = np.linalg.lstsq(np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)]), x, rcond=None)
    ratio = f / corner_hz if corner_hz else 0.0
    assert np.hypot(a, b) == pytest.approx(amp / np.sqrt(1 + ratio ** 2), rel=2e-3)
    lag = -np.arctan2(b, a)
    assert np.degrees(lag) == pytest.approx(np.degrees(np.arctan(ratio) + 2 * np.pi * f * latency_s), abs=0.05)


def test_load_ripple_has_the_set_amplitude_and_frequency():
    truth = _synthetic(20.0)
    load = sensors.sample(truth, seed=5, options=sensors.SensorOptions(load_ripple_n=10.0, load_ripple_hz=0.7))["load"]
    t, x = load["t_s"], load["normal_load_n"]
    x = x - np.polyval(np.polyfit(t, x, 1), t)  # less the tare drift
    n = x.size
    spec = 2 * np.abs(np.fft.rfft(x * np.hanning(n))) / np.hanning(n).sum()
    freq = np.fft.rfftfreq(n, d=np.median(np.diff(t)))
    i = np.argmax(spec[1:]) + 1
    assert freq[i] == pytest.approx(0.7, abs=0.03)
    assert spec[i] == pytest.approx(10.0, rel=0.1)


def test_toothed_wheel_hub_reads_zero_once_the_swing_is_under_a_tooth():
    teeth, rate = 120, 500.0
    pitch = 2 * np.pi / teeth
    omega = 2 * np.pi * 15.0  # a 15 Hz swing of 0.45 pitch peak to peak after 1 s of rolling at 10 rad/s
    truth = _synthetic(3.0, hub=lambda t: np.where(t < 1.0, 10.0, 0.225 * pitch * omega * np.cos(omega * (t - 1.0))))
    wheel = sensors.sample(truth, seed=7, options=sensors.SensorOptions(hub_teeth_per_rev=teeth))["wheel"]
    t, w = wheel["t_s"], wheel["wheel_speed_radps"]
    assert np.all(w[t > 1.05] == 0.0)  # the swing never moves the hub a whole tooth from the last count
    rolling = (t > 0.1) & (t < 0.99)
    step = pitch * rate
    assert np.allclose(w[rolling] / step, np.round(w[rolling] / step), atol=0.01)  # whole teeth per sample
    assert w[rolling].mean() == pytest.approx(10.0, rel=0.02)
    counts = sensors.tooth_counts(np.array([0.0, 0.9, 1.1, 0.2, -0.05, 0.3, 2.5, 0.9]) * pitch, pitch)
    np.testing.assert_array_equal(counts, [0, 0, 1, 1, 0, 0, 2, 1])  # one pitch of hysteresis, either way


def test_simulate_cli_passes_the_lock_and_sensor_flags(tmp_path):
    from rigreplay.replay.cli import main

    out = tmp_path / "kin.blf"
    assert main(["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
                 "-o", str(out), "--v0-mps", "6", "--rest-s", "0.2", "--lock-model", "kinematic", "--lock-tau-ms", "30",
                 "--speed-range-radps", "31.4", "--load-ripple-n", "10", "--hub-teeth", "500",
                 "--ring-lowpass-hz", "60", "--ring-latency-ms", "2"]) == 0
    truth = json.loads(Path(f"{out}.truth.json").read_text())
    assert truth["plans"][0]["lock_model"] == "kinematic" and truth["plans"][0]["lock_tau_s"] == pytest.approx(0.03)
    assert truth["sensor_options"] == dict(ring_rate_hz=1000.0, ring_noise_scale=1.0, speed_range_radps=31.4,
                                           load_ripple_n=10.0, load_ripple_hz=0.7, hub_teeth_per_rev=500,
                                           ring_lowpass_hz=60.0, ring_latency_s=0.002)
