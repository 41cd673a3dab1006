"""Fault injection: bad input and user mistakes give what could be read plus a warning that says
where, or a one-line ``error: <file>: <what>`` with a non-zero exit; never an internal error.
Each test names the item of the faults issue it covers."""
from __future__ import annotations

import json
import shutil
import struct
import warnings

import pytest

from rigreplay.decoders.can_frames import TruncatedLogWarning, read_frames
from rigreplay.decoders.mcap_log import read_mcap
from rigreplay.decoders.recording import open_recording
from rigreplay.replay.cli import main

from .conftest import SAMPLES

TIRE, RIG = str(SAMPLES / "tires/tire2.toml"), str(SAMPLES / "rig.toml")


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def blf_objects(raw: bytes) -> list[tuple[int, int]]:
    pos, objs = struct.unpack_from("<L", raw, 4)[0], []
    while pos < len(raw):
        _, _, _, size, _ = struct.unpack_from("<4sHHLL", raw, pos)
        objs.append((pos, size))
        pos += size + size % 4
    return objs


def frames_of(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        f = read_frames(path)
    return f, [str(w.message) for w in caught]


@pytest.fixture(scope="module")
def blf():
    raw = (SAMPLES / "tire2_v10.blf").read_bytes()
    return raw, blf_objects(raw), read_frames(SAMPLES / "tire2_v10.blf")


def test_1_export_of_a_truncated_log_writes_its_rrd(tmp_path, capsys):
    rc, _, err = run(capsys, "export", str(SAMPLES / "tire2_truncated.blf"), "-o", str(tmp_path / "t.rrd"))
    assert rc == 0 and (tmp_path / "t.rrd").stat().st_size > 0 and "keeping the" in err


def test_2_a_container_declaring_a_huge_size_keeps_every_frame_and_warns(tmp_path, blf):
    raw, objs, good = blf
    b = bytearray(raw)
    struct.pack_into("<L", b, objs[1][0] + 8, 0x7FFFFFFF)
    (tmp_path / "x.blf").write_bytes(bytes(b))
    f, said = frames_of(tmp_path / "x.blf")
    assert f.height == good.height and f["t_s"].equals(good["t_s"])
    assert any(f"damaged object header at byte {objs[1][0]}" in w for w in said)


def test_3_the_simulator_can_read_its_own_csv(tmp_path, capsys):
    rc, _, _ = run(capsys, "simulate", "--tire", TIRE, "--rig", RIG, "-o", str(tmp_path / "t.csv"))
    assert rc == 0
    rc, out, _ = run(capsys, "decode", str(tmp_path / "t.csv"), "-o", str(tmp_path / "t.parquet"))
    assert rc == 0 and "samples" in out


def test_4_batch_flags_do_not_override_the_tire_a_log_names(tmp_path, capsys):
    rc, out, _ = run(capsys, "batch", str(SAMPLES / "tire1_v10.asc"), "-o", str(tmp_path / "b"), "--tire", TIRE,
                     "--no-progress", "--json")
    assert rc == 0 and json.loads(out)[0]["tire"] == "tire1"


@pytest.mark.parametrize("where", [0.1, 0.5, 0.9])
def test_7_flipped_bytes_in_one_blf_container_keep_the_containers_after_it(tmp_path, blf, where):
    raw, objs, good = blf
    pos, size = objs[len(objs) // 2]
    b = bytearray(raw)
    at = pos + int(size * where)
    b[at:at + 4] = b"\xff\x00\xff\x00"
    (tmp_path / "x.blf").write_bytes(bytes(b))
    f, said = frames_of(tmp_path / "x.blf")
    later = good.filter(good["t_s"] > good["t_s"][int(good.height * 0.8)])  # frames of the last container
    assert f["t_s"].is_in(later["t_s"].implode()).sum() == later.height  # every frame after the damage is back
    assert f["t_s"].min() >= good["t_s"].min() and f["t_s"].max() <= good["t_s"].max()  # nothing invented
    assert any("corrupt container" in w or "broken object" in w for w in said)


@pytest.mark.parametrize("name", ["tire2_v10.mcap", "tire2_v10_rawcan.mcap"])
def test_6_an_mcap_cut_at_10_percent_keeps_what_it_holds(tmp_path, name):
    """(The protobuf twin's first zstd block is not complete at 10 %: nothing of it can be read,
    and the error says the chunk is cut.)"""
    raw = (SAMPLES / name).read_bytes()
    (tmp_path / name).write_bytes(raw[: len(raw) // 10])
    with pytest.warns(TruncatedLogWarning, match="cut by the end of the file"):
        log = read_mcap(tmp_path / name)
    assert sum(f.height for f in log.topics.values()) + (log.can_frames.height if log.can_frames is not None else 0) > 0


def json_mcap(path, payloads) -> None:
    """An MCAP of JSON messages on /rig/ring, one per payload (bytes), 1 ms apart."""
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(name="ring", encoding="jsonschema", data=b"{}")
        cid = w.register_channel(topic="/rig/ring", message_encoding="json", schema_id=sid)
        for i, data in enumerate(payloads):
            w.add_message(channel_id=cid, log_time=i * 10**6, publish_time=i * 10**6, data=data)
        w.finish()


def test_6_one_bad_json_message_in_a_hundred_is_skipped_and_counted(tmp_path):
    path = tmp_path / "s.mcap"
    json_mcap(path, [b"{not json" if i == 37 else json.dumps({"ring_speed_radps": 0.1 * i}).encode()
                     for i in range(100)])
    with pytest.warns(UserWarning, match="1 on /rig/ring"):
        log = read_mcap(path)
    assert log.topics["/rig/ring"].height == 99


def test_6_a_string_in_a_number_field_is_left_empty(tmp_path):
    path = tmp_path / "s.mcap"
    json_mcap(path, [json.dumps({"ring_speed_radps": "oops" if i == 7 else 1.0 * i}).encode() for i in range(50)])
    with pytest.warns(UserWarning, match="1 of 50 values"):
        col = read_mcap(path).topics["/rig/ring"]["ring_speed_radps"]
    assert col.dtype.is_float() and col.null_count() == 1


@pytest.mark.parametrize("argv, what", [
    (["bifurcation", "--tire", TIRE, "--rig", RIG, "--sweep", "kt_nm_per_rad=-100:100:3"], "must be > 0"),
    (["bifurcation", "--tire", TIRE, "--rig", RIG, "--v-min-mps", "20", "--v-max-mps", "1"], "v_min_mps < v_max_mps"),
    (["bifurcation", "--tire", TIRE, "--rig", RIG, "--load-n", "nan"], "--load-n"),
    (["bifurcation", "--tire", TIRE, "--rig", RIG, "--load-n", "-100"], "--load-n"),
    (["bifurcation", "--tire", TIRE, "--rig", RIG, "--sweep", "patch_length_m=0.1:0.3:3"], "patch_length_m"),
    (["bifurcation", "--tire", TIRE, "--rig", RIG, "--sweep", "mu_s=1:2:2", "--sweep", "mu_s=1:2:2"], "swept once"),
    (["simulate", "--tire", TIRE, "--rig", RIG, "-o", "x.blf", "--v0-mps", "0"], "--v0-mps"),
    (["simulate", "--tire", TIRE, "--rig", RIG, "-o", "x.blf", "--v0-mps", "inf"], "--v0-mps"),
    (["simulate", "--tire", TIRE, "--rig", RIG, "-o", "x.blf", "--v0-mps", "1e6"], "--v0-mps"),
    (["simulate", "--tire", TIRE, "--rig", RIG, "-o", "x.blf", "--seed", "-1"], "--seed"),
    (["view", str(SAMPLES / "tire2_v10.blf"), "--connect", "x"], "--connect"),
    (["view", str(SAMPLES / "tire2_v10.blf"), "--pace", "nan"], "--pace"),
    (["fit", str(SAMPLES / "tire2_v10.blf"), "--tire", TIRE, "--rig", RIG, "-o", "x.json"], ".toml"),
])
def test_12_13_user_mistakes_are_one_line_errors(capsys, tmp_path, monkeypatch, argv, what):
    monkeypatch.chdir(tmp_path)
    rc, _, err = run(capsys, *argv)
    assert rc == 1 and err.startswith("error: ") and what in err and "internal error" not in err
    assert not list(tmp_path.iterdir())  # nothing written


def test_12_a_channel_map_with_a_number_for_a_signal(tmp_path, capsys):
    (tmp_path / "map.toml").write_text("[roles.ring_speed_radps]\nsources = [{signal = 5}]\n")
    rc, _, err = run(capsys, "analyze", str(SAMPLES / "tire2_v10.blf"), "--channels", str(tmp_path / "map.toml"))
    assert rc == 1 and "signal must be a string" in err


def test_13_implausible_values_are_left_empty_and_warned(tmp_path):
    """A log of 0xFF payloads decodes to drum speeds of ~182 m/s and loads of -1 N: not measurements."""
    import can

    from rigreplay.replay.simulator.can_log import load_db

    db = load_db()
    log = tmp_path / "ff.log"
    with can.Logger(str(log)) as w:
        for i in range(2000):
            for name in ("RingSensor", "WheelEncoder", "DrumEncoder", "LoadCell", "Brake"):
                m = db.get_message_by_name(name)
                w.on_message_received(can.Message(timestamp=1.7e9 + i * 1e-3, arbitration_id=m.frame_id,
                                                  is_extended_id=m.is_extended_frame, data=b"\xff" * m.length))
    shutil.copy(SAMPLES / "rig.dbc", tmp_path / "rig.dbc")
    from rigreplay.models.errors import RigreplayError

    # no plausible ring sample is left: a clear error, after the warnings that say why
    with pytest.warns(UserWarning, match="outside the plausible"), pytest.raises(RigreplayError):
        open_recording(log)


def test_15_warnings_give_log_time_and_iso_time():
    _, said = frames_of(SAMPLES / "tire2_truncated.blf")
    assert any("s into the log (2026-11-03T10:00:04" in w for w in said)


def test_15_a_missing_path_in_a_batch_says_so(tmp_path, capsys):
    rc, out, _ = run(capsys, "batch", str(tmp_path / "nope.blf"), "-o", str(tmp_path / "b"), "--no-progress", "--json")
    row = json.loads(out)[0]
    assert rc == 2 and row["status"] == "error" and "No such file" in row["error"]


def test_contract_batch_exit_codes_and_fail_on(tmp_path, capsys):
    rc, _, _ = run(capsys, "batch", str(SAMPLES / "tire1_v10.asc"), "-o", str(tmp_path / "a"), "--no-progress",
                   "--fail-on", "unstable")
    assert rc == 0  # tire 1 is stable above the floor
    rc, _, err = run(capsys, "batch", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "b"), "--no-progress",
                     "--fail-on", "unstable")
    assert rc == 3 and "1 unstable" in err


def test_contract_analyze_json_carries_the_warnings(capsys):
    rc, out, _ = run(capsys, "analyze", str(SAMPLES / "tire2_truncated.blf"), "--json")
    assert rc == 0 and any("keeping the" in w["message"] and w["code"] == "reading" for w in json.loads(out)["warnings"])


def test_14_bifurcation_says_when_sigma_is_positive_at_the_top_of_the_range(tmp_path, capsys):
    (tmp_path / "t.toml").write_text((SAMPLES / "tires/tire2.toml").read_text().replace("ct_nms_per_rad = 1.5",
                                                                                          "ct_nms_per_rad = 0.3"))
    (tmp_path / "r.toml").write_text((SAMPLES / "rig.toml").read_text().replace('"compliant"', '"rigid"'))
    rc, out, _ = run(capsys, "bifurcation", "--tire", str(tmp_path / "t.toml"), "--rig", str(tmp_path / "r.toml"), "--json")
    doc = json.loads(out)
    assert rc == 0 and doc["v_star_mps"] is None and doc["unstable_at_v_max"] is True
    rc, out, _ = run(capsys, "bifurcation", "--tire", str(tmp_path / "t.toml"), "--rig", str(tmp_path / "r.toml"),
                     "--v-max-mps", "60", "--json")
    assert json.loads(out)["v_star_mps"] == pytest.approx(32.7, abs=0.1)  # an eigenvalue scan's answer


def test_14_a_sweep_finds_a_narrow_low_speed_band(tmp_path, tire1, rig):
    import dataclasses

    from rigreplay.models import crossings, sweep

    soft = dataclasses.replace(rig, kst_nm_per_rad=2000.0)
    single = crossings(tire1, soft).v_star_mps
    swept = sweep(tire1, rig, {"kst_nm_per_rad": [2000.0]}).v_star_mps[0]
    assert single == pytest.approx(0.298, abs=0.005) and swept == pytest.approx(single, abs=1e-3)


def test_16_killing_the_batch_ends_its_workers(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    logs = tmp_path / "logs"
    logs.mkdir()
    for name in ("tire2_v10.blf", "tire1_v10.asc", "tire1_v10.log", "tire2_two_events.blf"):
        for suffix in ("", ".manifest.json"):
            shutil.copy(SAMPLES / (name + suffix), logs / (name + suffix))
    shutil.copy(SAMPLES / "rig.dbc", logs / "rig.dbc")
    (logs / "tires").mkdir()
    for t in ("tire1.toml", "tire2.toml"):
        shutil.copy(SAMPLES / "tires" / t, logs / "tires" / t)
    shutil.copy(SAMPLES / "rig.toml", logs / "rig.toml")
    p = subprocess.Popen([sys.executable, "-m", "rigreplay.replay.cli", "batch", str(logs), "-o", str(tmp_path / "o"),
                          "--workers", "2", "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids: list[str] = []
    for _ in range(200):  # the workers are up once the parent has children
        kids = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True, text=True).stdout.split()
        if len(kids) >= 2 or p.poll() is not None:
            break
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(os.path.exists(f"/proc/{k}") for k in kids):
        time.sleep(0.1)
    assert kids and not [k for k in kids if os.path.exists(f"/proc/{k}")]


def test_5_a_garbage_line_in_a_candump_log_is_skipped_and_counted(tmp_path):
    lines = (SAMPLES / "tire1_v10.log").read_text().splitlines(True)
    lines.insert(len(lines) // 3, "garbage !!! not a frame\n")
    (tmp_path / "g.log").write_text("".join(lines))
    f, said = frames_of(tmp_path / "g.log")
    assert f.height == read_frames(SAMPLES / "tire1_v10.log").height
    assert any("1 line(s) that are not .log frames skipped" in w for w in said)


def test_10_11_a_cut_dbc_and_a_cut_asc_warn(tmp_path):
    from rigreplay.decoders.can_signals import DecodeWarning, load_dbc

    text = (SAMPLES / "rig.dbc").read_text()
    (tmp_path / "cut.dbc").write_text(text[: len(text) // 2])
    with pytest.warns(DecodeWarning, match="may be cut"):
        load_dbc(tmp_path / "cut.dbc")
    raw = (SAMPLES / "tire1_v10.asc").read_bytes()
    (tmp_path / "cut.asc").write_bytes(raw[: len(raw) // 2])
    _, said = frames_of(tmp_path / "cut.asc")
    assert any("no 'End TriggerBlock' line" in w for w in said)


def test_8_a_cut_mf4_is_a_clear_error_without_a_library_traceback(tmp_path, capsys):
    rc, _, _ = run(capsys, "simulate", "--tire", TIRE, "--rig", RIG, "-o", str(tmp_path / "t.mf4"))
    assert rc == 0
    raw = (tmp_path / "t.mf4").read_bytes()
    (tmp_path / "cut.mf4").write_bytes(raw[: len(raw) // 2])
    rc, _, err = run(capsys, "decode", str(tmp_path / "cut.mf4"), "-o", str(tmp_path / "x.parquet"))
    assert rc == 1 and err.startswith(f"error: {tmp_path / 'cut.mf4'}: ") and "Traceback" not in err
    # the message says what is missing: the layout (written after the data) lies past the cut
    assert f"past the end of the file (byte {len(raw) // 2})" in err and "channel layout" in err


def test_8_mf4_layout_reasons_follow_the_block_links(tmp_path):
    from rigreplay.decoders.mf4_layout import unreadable_reason

    run_ok = main(["simulate", "--tire", TIRE, "--rig", RIG, "-o", str(tmp_path / "t.mf4")])
    assert run_ok == 0
    raw = (tmp_path / "t.mf4").read_bytes()
    assert unreadable_reason(tmp_path / "t.mf4") is None  # intact: every link lands on a block
    for frac in (0.1, 0.5, 0.9, 0.97, 0.999):
        cut = tmp_path / "c.mf4"
        cut.write_bytes(raw[: int(len(raw) * frac)])
        why = unreadable_reason(cut)
        assert why is not None and (f"byte {int(len(raw) * frac)}" in why or "is cut" in why), (frac, why)
    damaged = bytearray(raw)
    hd_first_dg = int.from_bytes(raw[88:96], "little")  # ##HD at 64: 24-byte header, then link 0
    damaged[hd_first_dg: hd_first_dg + 4] = b"XXXX"
    (tmp_path / "d.mf4").write_bytes(bytes(damaged))
    assert "holds no block" in unreadable_reason(tmp_path / "d.mf4")
