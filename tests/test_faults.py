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

from .conftest import ROOT, SAMPLES

TIRE, RIG = str(SAMPLES / "tires/tire2.toml"), str(SAMPLES / "rig.toml")


def run(capsys, *argv):
    capsys.readouterr()  # what came before (a session fixture's set-up) is not this command's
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_4_batch_flags_do_not_override_the_tire_a_log_names(tmp_path, capsys):
    rc, out, _ = run(capsys, "batch", str(SAMPLES / "tire1_v10.asc"), "-o", str(tmp_path / "b"), "--tire", TIRE,
                     "--no-progress", "--json", "--tables-only")
    assert rc == 0 and json.loads(out)["rows"][0]["tire"] == "tire1" and json.loads(out)["logs"][0]["tire"] == "tire1"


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
    from rigreplay.decoders.notes import attached

    with pytest.raises(RigreplayError) as info:
        open_recording(log)
    assert any("outside the plausible" in n for n in attached(info.value))  # the notes go with the error


def test_15_warnings_give_log_time_and_iso_time():
    _, said = frames_of(SAMPLES / "tire2_truncated.blf")
    assert any("s into the log (2026-11-03T10:00:04" in w for w in said)


@pytest.mark.slow
def test_15_a_missing_path_in_a_batch_says_so(tmp_path, capsys):
    rc, out, _ = run(capsys, "batch", str(tmp_path / "nope.blf"), "-o", str(tmp_path / "b"), "--no-progress", "--json")
    row = json.loads(out)["rows"][0]
    assert rc == 2 and row["status"] == "error" and "No such file" in row["error"]
    assert json.loads(out)["logs"] == [{"file": row["file"], "status": "error", "error": row["error"]}]


@pytest.mark.slow
def test_contract_batch_exit_codes_and_fail_on(tmp_path, capsys):
    rc, _, _ = run(capsys, "batch", str(SAMPLES / "tire1_v10.asc"), "-o", str(tmp_path / "a"), "--no-progress",
                   "--fail-on", "unstable", "--tables-only")
    assert rc == 0  # tire 1 is stable above the floor
    rc, _, err = run(capsys, "batch", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "b"), "--no-progress",
                     "--fail-on", "unstable", "--tables-only")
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
    # the eigenvalue scan's answer, against the paper's closed form for a rigid suspension (eqs 16-19:
    # unstable where -g'(v) R^2 F_z - C_T > 0), g(v) = mu_c + (mu_s - mu_c) exp(-(v/v_s)^alpha) written out here
    import tomllib

    from scipy import optimize

    import numpy as np

    tire, rig = tomllib.loads((tmp_path / "t.toml").read_text()), tomllib.loads((tmp_path / "r.toml").read_text())

    def margin(v, h=1e-6):
        def g(x):
            return tire["mu_c"] + (tire["mu_s"] - tire["mu_c"]) * np.exp(-(x / tire["vs_mps"]) ** tire["alpha"])
        return -(g(v + h) - g(v - h)) / (2 * h) * tire["radius_m"] ** 2 * rig["normal_load_n"] - tire["ct_nms_per_rad"]

    assert json.loads(out)["v_star_mps"] == pytest.approx(optimize.brentq(margin, 5.0, 60.0), abs=0.05)


def test_14_a_sweep_finds_a_narrow_low_speed_band(tmp_path, tire1, rig):
    import dataclasses

    from rigreplay.models import crossings, sweep

    soft = dataclasses.replace(rig, kst_nm_per_rad=2000.0)
    single = crossings(tire1, soft).v_star_mps
    swept = sweep(tire1, rig, {"kst_nm_per_rad": [2000.0]}).v_star_mps[0]
    # the independent generator's own Jacobian (bench/indep_sim.py) of the same tire on the same soft rig
    import sys

    sys.path.insert(0, str(ROOT / "bench"))
    import indep_sim

    p = indep_sim.Params(KT=tire1.kt_nm_per_rad, CT=tire1.ct_nms_per_rad, Jr=tire1.jr_kgm2, R=tire1.radius_m,
                         L=tire1.patch_length_m, s0=tire1.sigma0_per_m, s1=tire1.sigma1_s_per_m, s2=tire1.sigma2_s_per_m,
                         mus=tire1.mu_s, muc=tire1.mu_c, vs=tire1.vs_mps, alpha=tire1.alpha, KST=2000.0,
                         CST=rig.cst_nms_per_rad, Jw=rig.jw_kgm2, Fz=rig.normal_load_n, M=rig.drum_mass_kg)
    assert single == pytest.approx(indep_sim.crossings(p)[1], abs=0.005) and swept == pytest.approx(single, abs=1e-3)


@pytest.mark.slow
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


@pytest.mark.slow
def test_8_a_cut_mf4_is_a_clear_error_without_a_library_traceback(tmp_path, capsys, simulated_mf4):
    raw = simulated_mf4.read_bytes()
    (tmp_path / "cut.mf4").write_bytes(raw[: len(raw) // 2])
    shutil.copy(simulated_mf4.parent / "rig.dbc", tmp_path)  # the DBC the simulator wrote beside it
    rc, _, err = run(capsys, "decode", str(tmp_path / "cut.mf4"), "-o", str(tmp_path / "x.parquet"))
    assert rc == 1 and err.startswith(f"error: {tmp_path / 'cut.mf4'}: ") and "Traceback" not in err
    # the message says what is missing: the layout (written after the data) lies past the cut
    assert f"past the end of the file (byte {len(raw) // 2})" in err and "channel layout" in err


@pytest.mark.slow
def test_8_mf4_layout_reasons_follow_the_block_links(tmp_path, simulated_mf4):
    from rigreplay.decoders.mf4_layout import unreadable_reason

    raw = simulated_mf4.read_bytes()
    assert unreadable_reason(simulated_mf4) is None  # intact: every link lands on a block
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


# ---------------------------------------------------------------- round two: never hang, never
# overwrite an input, never succeed on nothing (test_r2_<item>_...: the item of the second faults issue)

import contextlib  # noqa: E402
import os  # noqa: E402
import re  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402


@contextlib.contextmanager
def bounded(seconds: float = 60.0):
    """The block fails (instead of hanging the suite) when it runs longer than ``seconds``."""
    def hang(*_):
        raise TimeoutError(f"still running after {seconds} s: a hang")

    old = signal.signal(signal.SIGALRM, hang)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def rrd_verify(path) -> None:
    """Every .rrd a test writes is checked by the SDK's own verifier."""
    from rigreplay.replay.rerun_out.sinks import viewer_executable

    done = subprocess.run([viewer_executable(), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]


def one_line_error(rc, err, *what):
    lines = [x for x in err.splitlines() if x.startswith("error: ")]
    assert rc != 0 and len(lines) == 1 and "internal error" not in err and "Traceback" not in err, err
    for w in what:
        assert w in lines[0], (w, lines[0])


def sample_copy(tmp_path, name: str):
    """A sample log with its manifest, DBC, tire and rig files in ``tmp_path``."""
    for f in (name, name + ".manifest.json", "rig.dbc", "rig.toml", "tires/tire1.toml", "tires/tire2.toml"):
        if (SAMPLES / f).exists():
            (tmp_path / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(SAMPLES / f, tmp_path / f)
    return tmp_path / name


def with_manifest(log, **changes):
    doc = json.loads((SAMPLES / (log.name + ".manifest.json")).read_text()) if (
        SAMPLES / (log.name + ".manifest.json")).exists() else {}
    doc.update(changes)
    log.with_name(log.name + ".manifest.json").write_text(json.dumps(doc))


@pytest.mark.parametrize("command", ["analyze", "decode"])
def test_r2_1_a_dbc_that_is_a_fifo_nobody_writes_is_refused_not_waited_on(tmp_path, capsys, command):
    log = sample_copy(tmp_path, "tire2_v10.blf")
    os.mkfifo(tmp_path / "pipe.dbc")
    with_manifest(log, dbc="pipe.dbc")
    argv = [command, str(log)] + (["-o", str(tmp_path / "x.parquet")] if command == "decode" else [])
    with bounded(60):
        rc, _, err = run(capsys, *argv)
    one_line_error(rc, err, "pipe.dbc", "FIFO")
    assert not (tmp_path / "x.parquet").exists()


@pytest.mark.parametrize("what, flag", [("tire file", "--tire"), ("channel map", "--channels"), ("DBC", "--dbc")])
def test_r2_1_16_fifos_and_devices_given_for_side_files_are_one_line_errors(tmp_path, capsys, what, flag):
    log = sample_copy(tmp_path, "tire2_v10.blf")
    os.mkfifo(tmp_path / "pipe")
    for bad, kind in ((tmp_path / "pipe", "FIFO"), ("/dev/zero", "character device")):
        with bounded(60):
            rc, _, err = run(capsys, "analyze", str(log), flag, str(bad))
        one_line_error(rc, err, str(bad), kind)


def test_r2_16_a_manifest_naming_dev_zero_and_huge_files_are_refused(tmp_path, capsys):
    log = sample_copy(tmp_path, "tire2_v10.blf")
    with_manifest(log, tire_file="/dev/zero")
    with bounded(60):
        rc, _, err = run(capsys, "analyze", str(log))
    one_line_error(rc, err, "/dev/zero", "not a regular file")
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(17 << 20)  # sparse: 17 MB of nothing
    for flag in ("--tire", "--channels", "--dbc"):
        rc, _, err = run(capsys, "analyze", str(log), flag, str(big))
        one_line_error(rc, err, str(big), "more than the 16.0 MB")


@pytest.mark.slow
def test_r2_2_a_symlink_loop_under_a_recursive_glob_ends_and_counts_each_log_once(tmp_path, capsys):
    from rigreplay.replay.batch import expand

    d = tmp_path / "logs"
    sample_copy(d, "tire2_v10.blf")
    (d / "loop").symlink_to(".")
    (d / "again.blf").symlink_to("tire2_v10.blf")  # the same file by a second name: once
    with bounded(60):
        found = expand([f"{d}/**/*.blf"])
        assert found == [d / "tire2_v10.blf"] or found == [d / "again.blf"]
        rc, out, _ = run(capsys, "batch", f"{d}/**/*.blf", "-o", str(tmp_path / "out"), "--no-progress", "--json",
                         "--workers", "1", "--tables-only")
    assert rc == 0 and len({r["file"] for r in json.loads(out)["rows"]}) == 1


def test_r2_4_outputs_that_are_inputs_are_refused_and_the_inputs_kept(tmp_path, capsys):
    log = sample_copy(tmp_path, "tire1_v10.log")
    assert main(["decode", str(log), "-o", str(tmp_path / "t.csv"), "--table", "frames"]) == 0
    csv = tmp_path / "t.csv"
    shutil.copy(tmp_path / "tire1_v10.log.manifest.json", tmp_path / "t.csv.manifest.json")
    before = csv.read_bytes()
    capsys.readouterr()
    rc, _, err = run(capsys, "decode", str(csv), "-o", str(csv))
    one_line_error(rc, err, "is the input")
    (tmp_path / "link.csv").symlink_to(csv)
    rc, _, err = run(capsys, "decode", str(csv), "-o", str(tmp_path / "link.csv"))  # the same file by a link
    one_line_error(rc, err, "is the input")
    assert csv.read_bytes() == before
    rc, _, err = run(capsys, "decode", str(log), "-o", str(tmp_path / "rig.dbc.csv"), "--dbc", str(tmp_path / "rig.dbc"))
    assert rc == 0  # a new file beside the inputs is fine
    tire = tmp_path / "tires/tire1.toml"
    text = tire.read_text()
    rc, _, err = run(capsys, "fit", str(log), "--tire", str(tire), "--rig", str(tmp_path / "rig.toml"), "-o", str(tire))
    one_line_error(rc, err, "is the input", "--force")
    assert tire.read_text() == text


def test_r2_4_14_a_batch_whose_output_folder_is_its_input_folder_is_an_error(tmp_path, capsys):
    d = tmp_path / "logs"
    log = sample_copy(d, "tire1_v10.asc")
    listing = sorted(p.name for p in d.rglob("*"))
    for out in (d, d / "."):
        rc, out_text, err = run(capsys, "batch", str(d), "-o", str(out), "--json", "--no-progress")
        one_line_error(rc, err, "input folder")
        assert out_text.strip() == ""
    rc, _, err = run(capsys, "batch", str(d / "tires"), "-o", str(d), "--json", "--no-progress")
    one_line_error(rc, err)
    rc, _, err = run(capsys, "batch", str(log), "-o", str(log), "--no-progress")  # a log as the output folder
    one_line_error(rc, err, "is a file")
    assert sorted(p.name for p in d.rglob("*")) == listing  # nothing written into the logs' folder


def test_r2_other_a_batch_of_nothing_exits_2_and_writes_nothing(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    for what in (str(tmp_path / "empty"), str(tmp_path / "empty" / "*.blf"), str(tmp_path / "nowhere" / "**" / "*.blf")):
        rc, _, err = run(capsys, "batch", what, "-o", str(tmp_path / "out"), "--no-progress")
        assert rc == 2 and err.startswith("error: ") and "no " in err
        assert not (tmp_path / "out").exists()


def test_r2_5_a_device_as_the_output_is_refused_and_left_alone(tmp_path, capsys):
    rc, _, err = run(capsys, "decode", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "d.parquet"))
    assert rc == 0
    from rigreplay.replay.atomic import atomic_path
    from rigreplay.replay.errors import OutputError

    with pytest.raises(OutputError, match="not a file to write"), atomic_path("/dev/full") as tmp:
        tmp.write_bytes(b"x")
    assert os.path.exists("/dev/full") and not os.path.isfile("/dev/full")  # the device node is still there


def test_r2_5_a_table_the_disk_did_not_take_is_an_error(tmp_path, capsys, monkeypatch):
    """The writer produces less than it was given (as on a full disk, where the cut shows after
    close): the rows read back from the file are checked, and nothing takes the final name."""
    import rigreplay.replay.table_sink as sink

    real = sink.TABLE_SINKS[".parquet"]

    def short(lf, path):  # the file ends up holding 100 rows of thousands
        import polars as pl

        real(lf, path)
        pl.read_parquet(path).head(100).write_parquet(path)

    monkeypatch.setitem(sink.TABLE_SINKS, ".parquet", short)
    rc, _, err = run(capsys, "decode", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "x.parquet"))
    one_line_error(rc, err, "x.parquet", "holds 100 of the")
    assert not list(tmp_path.iterdir())

    def cut(lf, path):
        real(lf, path)
        with open(path, "r+b") as f:
            f.truncate(os.path.getsize(path) // 2)

    monkeypatch.setitem(sink.TABLE_SINKS, ".parquet", cut)
    rc, _, err = run(capsys, "decode", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "x.parquet"))
    one_line_error(rc, err, "x.parquet", "does not read back")
    assert not list(tmp_path.iterdir())


def test_r2_5_an_rrd_the_disk_did_not_take_is_an_error(tmp_path, capsys, monkeypatch):
    import rerun as rr

    real = rr.RecordingStream.disconnect
    cut_paths = []

    def save(self, path, default_blueprint=None, **kw):
        cut_paths.append(path)
        return real_save(self, path, default_blueprint=default_blueprint, **kw)

    def disconnect(self):
        real(self)
        for p in cut_paths:  # what a full disk leaves: the start of the stream, no footer
            with open(p, "r+b") as f:
                f.truncate(os.path.getsize(p) * 2 // 3)

    real_save = rr.RecordingStream.save
    monkeypatch.setattr(rr.RecordingStream, "save", save)
    monkeypatch.setattr(rr.RecordingStream, "disconnect", disconnect)
    rc, _, err = run(capsys, "export", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "x.rrd"))
    one_line_error(rc, err, "x.rrd", "incomplete")
    assert not list(tmp_path.iterdir())


def _tmpfs(path, size: str):
    """A small tmpfs at ``path`` when this runs as root and may mount (else the test is skipped)."""
    path.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                                           capture_output=True).returncode != 0:
        pytest.skip("needs root and mount for a small tmpfs")
    return path


@pytest.mark.parametrize("argv", [["decode", "-o", "full.parquet"], ["decode", "-o", "full.csv"],
                                  ["export", "-o", "full.rrd"]])
@pytest.mark.slow
def test_r2_5_writing_to_a_full_filesystem_is_an_error(tmp_path, capsys, argv):
    disk = _tmpfs(tmp_path / "disk", "128k")
    try:
        rc, _, err = run(capsys, argv[0], str(SAMPLES / "tire2_two_events.blf"), argv[1], str(disk / argv[2]))
        one_line_error(rc, err, argv[2])
        assert not os.listdir(disk)  # no partial file left, under any name
    finally:
        subprocess.run(["umount", str(disk)], check=False)


@pytest.mark.parametrize("share", [0.01, 0.10, 0.25])
def test_r2_6_a_candump_log_cut_mid_line_warns(tmp_path, share):
    raw = (SAMPLES / "tire1_v10.log").read_bytes()
    cut = raw[: int(len(raw) * share)]
    assert not cut.endswith(b"\n")
    (tmp_path / "c.log").write_bytes(cut)
    f, said = frames_of(tmp_path / "c.log")
    assert f.height == cut.count(b"\n") and any("last line is cut" in w for w in said)


def test_r2_6_13_damaged_lines_in_an_asc_are_skipped_counted_and_the_rest_kept(tmp_path):
    raw = (SAMPLES / "tire1_v10.asc").read_bytes()
    good = read_frames(SAMPLES / "tire1_v10.asc")
    zeroed = bytearray(raw)
    zeroed[300000:300000 + 4096] = bytes(4096)
    flipped = bytearray(raw)
    flipped[20063] ^= 0xFF  # the byte of the issue: a data byte of frame 262
    for name, data in (("z.asc", zeroed), ("f.asc", flipped)):
        (tmp_path / name).write_bytes(bytes(data))
        f, said = frames_of(tmp_path / name)
        assert good.height - 100 <= f.height < good.height, name
        assert any(re.search(r"1 damaged line\(s\) .* \(\d+ bytes: the frames in them are lost; the first at byte", w)
                   for w in said), said


def _mutate_lines(src, dst, edit) -> int:
    lines = src.read_text().splitlines(True)
    i = len(lines) // 2
    edit(lines, i)
    dst.write_text("".join(lines))
    return i


def _csv_of(tmp_path):
    import can

    path = tmp_path / "t.csv"
    with can.Logger(str(path)) as w:
        for m in can.LogReader(str(SAMPLES / "tire1_v10.log")):
            w.on_message_received(m)
    return path


def _stamp(line: str, new: str) -> str:
    """bench_faults' own rewrite of a line's timestamp (the battery and this test damage logs alike)."""
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_faults import stamp_time

    return stamp_time(line, new)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["asc", "csv", "log"])
@pytest.mark.parametrize("kind", ["nan", "inf", "back", "years"])
def test_r2_7_implausible_timestamps_are_dropped_and_said_in_decode_as_in_analyze(tmp_path, capsys, fmt, kind):
    src = _csv_of(tmp_path) if fmt == "csv" else SAMPLES / f"tire1_v10.{fmt}"
    epoch = fmt != "asc"
    new = {"nan": "nan", "inf": "inf", "back": "1793699000.0" if epoch else "1.0",
           "years": "2793700000.0" if epoch else "99999999.0"}[kind]
    n = {"nan": 1, "inf": 1, "back": 40, "years": 3}[kind]
    log = tmp_path / f"m.{fmt}"
    _mutate_lines(src, log, lambda lines, i: lines.__setitem__(slice(i, i + n),
                                                                 [_stamp(x, new) for x in lines[i:i + n]]))
    sample_copy(tmp_path, "tire1_v10.asc")
    with_manifest(log, tire_file="tires/tire1.toml", rig_file="rig.toml", dbc="rig.dbc")
    said = {}
    for command in ("decode", "analyze"):
        argv = [command, str(log)] + (["-o", str(tmp_path / "o.parquet")] if command == "decode" else ["--json"])
        rc, out, err = run(capsys, *argv)
        assert rc == 0, err
        said[command] = [x for x in err.splitlines() if "implausible timestamps" in x or "damaged line" in x]
        assert said[command], err
    assert said["decode"] == said["analyze"]  # one rule, one warning, whichever command reads the log
    duration = json.loads(out)["duration_s"]
    assert 6.0 < duration < 7.0  # nothing a year away, nothing stretched


@pytest.mark.slow
def test_r2_7_12_an_mcap_message_at_log_time_2_63_is_dropped_and_the_rrd_verifies(tmp_path, capsys):
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_faults import mcap_with_a_huge_time

    log = tmp_path / "huge.mcap"
    mcap_with_a_huge_time(SAMPLES / "tire2_v10.mcap", log)
    sample_copy(tmp_path, "tire2_v10.blf")
    rc, out, err = run(capsys, "analyze", str(log), "--json")
    doc = json.loads(out)
    assert rc == 0 and doc["duration_s"] < 10 and doc["events"][0]["t_lock_s"] < 10
    assert any("implausible log times" in w["message"] for w in doc["warnings"])
    rc, _, err = run(capsys, "export", str(log), "-o", str(tmp_path / "h.rrd"))
    assert rc == 0 and "implausible log times" in err
    rrd_verify(tmp_path / "h.rrd")


def test_r2_8_a_dbc_signal_with_scale_0_is_named_at_load_and_never_decoded_to_garbage(tmp_path, capsys):
    log = sample_copy(tmp_path, "tire2_v10.blf")
    dbc = tmp_path / "rig.dbc"
    dbc.write_text(dbc.read_text().replace("DrumSpeed : 0|16@1+ (0.01,0)", "DrumSpeed : 0|16@1+ (0,0)"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no numpy "invalid value" leaks
        rc, _, err = run(capsys, "decode", str(log), "-o", str(tmp_path / "x.parquet"))
    assert "DrumEncoder.DrumSpeed (scale 0)" in err and "RuntimeWarning" not in err
    one_line_error(rc, err, "dyno_speed_mps")  # the drum speed has no value left: a clear error, no garbage
    assert not (tmp_path / "x.parquet").exists()


@pytest.mark.slow
def test_r2_13_bad_rows_in_a_csv_log_are_skipped_and_the_rest_kept(tmp_path):
    src = _csv_of(tmp_path)
    n_all = read_frames(src).height
    for kind, col, value in (("data", -1, "nan\n"), ("dlc", 5, "inf")):
        def edit(lines, i, col=col, value=value):
            parts = lines[i].split(",")
            parts[col] = value
            lines[i] = ",".join(parts)
        out = tmp_path / f"bad_{kind}.csv"
        _mutate_lines(src, out, edit)
        f, said = frames_of(out)
        assert f.height == n_all - 1 and any("1 line(s) that are not .csv frames skipped" in w for w in said), kind


def test_r2_other_a_csv_signal_table_given_as_a_log_is_a_one_line_error(tmp_path, capsys):
    rc, _, _ = run(capsys, "decode", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "sig.csv"))
    assert rc == 0
    rc, _, err = run(capsys, "decode", str(tmp_path / "sig.csv"), "-o", str(tmp_path / "x.parquet"), "--dbc",
                     str(SAMPLES / "rig.dbc"))
    one_line_error(rc, err, "no line of it is a .csv frame", "timestamp,arbitration_id")
    assert "unpack" not in err


@pytest.mark.parametrize("key, value", [("jr_kgm2", "1e-300"), ("jr_kgm2", "1e300"), ("kt_nm_per_rad", "1e300"),
                                        ("ct_nms_per_rad", "1e300")])
def test_r2_15_parameters_outside_the_plausible_range_name_the_key(tmp_path, capsys, key, value):
    text = (SAMPLES / "tires/tire1.toml").read_text()
    text = re.sub(rf"^{key} = .*$", f"{key} = {value}", text, flags=re.M)
    (tmp_path / "t.toml").write_text(text)
    for argv in (["analyze", str(SAMPLES / "tire1_v10.asc")], ["bifurcation", "--rig", str(SAMPLES / "rig.toml")]):
        rc, _, err = run(capsys, *argv, "--tire", str(tmp_path / "t.toml"))
        one_line_error(rc, err, key, "plausible range")


def test_r2_15_a_rig_stiffness_of_1e300_and_an_unsolvable_model(tmp_path, capsys, tire2, rig):
    import numpy as np

    from rigreplay.models.errors import ModelError
    from rigreplay.models.stability import eigenvalues

    (tmp_path / "r.toml").write_text((SAMPLES / "rig.toml").read_text().replace("kst_nm_per_rad = 9400.0",
                                                                                "kst_nm_per_rad = 1e300"))
    rc, _, err = run(capsys, "bifurcation", "--tire", TIRE, "--rig", str(tmp_path / "r.toml"))
    one_line_error(rc, err, "kst_nm_per_rad", "plausible range")
    with pytest.raises(ModelError, match="not finite"):
        eigenvalues(np.full((5, 5), np.inf), np.array([1.0]))


def test_r2_17_long_series_go_to_rerun_a_piece_at_a_time(monkeypatch, tire2_analysis, tmp_path):
    """The .rrd of an hour-long log is written in bounded memory: each long series is sent in
    pieces, the stream flushed between them (bench_faults.py --memory measures the peak)."""
    import rigreplay.replay.rerun_out.send as send
    from rigreplay.replay.rerun_out.rrd_file import write_rrd

    monkeypatch.setattr(send, "SEND_CHUNK_SAMPLES", 1000)
    sent = []
    real = send.rr.send_columns
    monkeypatch.setattr(send.rr, "send_columns", lambda path, indexes, columns, recording: (
        sent.append((path, len(indexes[0].as_arrow_array()))), real(path, indexes, columns, recording=recording))[1])
    write_rrd(tire2_analysis, tmp_path / "x.rrd")
    assert sent and max(n for _, n in sent) <= 1000
    assert sum(n for p, n in sent if p.endswith("/ring_speed_radps")) >= tire2_analysis.recording.frame.height
    rrd_verify(tmp_path / "x.rrd")


def test_r2_other_debug_after_the_command_and_workers_0_and_minus_3(tmp_path, capsys):
    rc, _, err = run(capsys, "export", str(tmp_path / "nope.blf"), "-o", str(tmp_path / "x.rrd"), "--debug")
    assert rc == 1 and "Traceback" in err and "unrecognized" not in err
    said = set()
    for n in ("0", "-3"):
        rc, _, err = run(capsys, "batch", str(SAMPLES / "tire2_v10.blf"), "-o", str(tmp_path / "b"), "--workers", n)
        assert rc == 1
        said.add(err.replace(repr(n), "N"))
    assert len(said) == 1 and "must be a whole number >= 1" in said.pop()
    assert not (tmp_path / "b").exists()


def test_r2_1_a_log_that_is_a_fifo_is_refused(tmp_path, capsys):
    os.mkfifo(tmp_path / "pipe.blf")
    shutil.copy(SAMPLES / "rig.dbc", tmp_path / "rig.dbc")
    with bounded(60):
        rc, _, err = run(capsys, "decode", str(tmp_path / "pipe.blf"), "-o", str(tmp_path / "x.parquet"))
    one_line_error(rc, err, "FIFO")


@pytest.mark.slow
def test_r2_bench_faults_prints_its_table_quickly(tmp_path):
    """The battery's table (bench/bench_faults.py --battery --quick) runs in the suite: 0 wrong
    successes, hangs, internal errors and inputs destroyed. Its rows where the process boundary is
    what is tested (a FIFO and a silent server that would hang it, a full filesystem, a huge file
    under a memory limit): every row's behaviour is also a test of this file or test_http.py, run
    in-process (the other twelve rows as subprocesses took 11 of the suite's seconds)."""
    done = subprocess.run([sys.executable, str(SAMPLES.parent / "bench/bench_faults.py"), "--battery", "--quick",
                           "--rows", "1", "3", "5", "16", "--workdir", str(tmp_path)], capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "target (no wrong success, hang, internal error or destroyed input): met" in done.stdout, done.stdout
