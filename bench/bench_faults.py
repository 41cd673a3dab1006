"""Hostile inputs and faults, two tables.

The battery (``--battery``; the faults issues, a category per row): hostile inputs made from the
sample logs — FIFOs and devices named as files, symlink loops, servers that never answer,
outputs that are inputs, full disks, cut / zeroed / flipped text logs, implausible timestamps,
bad DBCs and parameter files, URLs — each run as the CLI in a subprocess with a timeout and
classed: a clean error (one ``error:`` line), correct (with the warning that says what was
wrong), a wrong success (exit 0 on nothing, or on damage without a word), a hang, an internal
error, data lost (a check of what was kept failed), an input destroyed. Target: no wrong success,
hang, internal error or destroyed input. ``--quick``: one case per row; ``--rows N ...``: only those
rows (by number; "other"); ``--memory``: item 17,
the peak memory of ``export`` against ``analyze`` of an hour-long BLF and candump log (simulated
once, ~2 min; target <= 1 GB).

The corruption trial (``--corruption``): for each log, N single-point corruptions at random
places (one flipped byte, or 16 zeroed bytes); the kept fraction of all frames and of the
*intact* ones — outside the one container (BLF) or chunk (MCAP) the corruption hit, which no
reader can vouch for. Target: at least 90 % of the intact frames kept.

    .venv/bin/python bench/bench_faults.py [--battery | --corruption] [--quick] [--rows N ...] [--memory] [--n 40]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import resource
import shutil
import struct
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def blf_containers(raw: bytes):
    pos, out = struct.unpack_from("<L", raw, 4)[0], []
    while pos < len(raw):
        _, _, _, size, _ = struct.unpack_from("<4sHHLL", raw, pos)
        out.append((pos, pos + size))
        pos += size + size % 4
    return out


def count(path: Path) -> int:
    from rigreplay.decoders.can_frames import read_frames
    from rigreplay.decoders.mcap_log import read_mcap

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if path.suffix == ".mcap":
                log = read_mcap(path)
                return sum(f.height for f in log.topics.values())
            return read_frames(path).height
        except Exception:
            return 0


def mcap_chunks(path: Path):
    """(start byte, end byte) of each chunk, from the file's own chunk index."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    return [(ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length) for ci in s.chunk_indexes]


def trial(path: Path, n: int, rng) -> dict:
    raw = path.read_bytes()
    total = count(path)
    blocks = blf_containers(raw) if path.suffix == ".blf" else mcap_chunks(path)
    kept, kept_intact = [], []
    with tempfile.TemporaryDirectory() as d:
        bad = Path(d) / path.name
        for k in range(n):
            b = bytearray(raw)
            at = int(rng.integers(len(raw) // 100, len(raw)))
            if k % 2:
                b[at] ^= 0xFF
            else:
                b[at:at + 16] = bytes(16)
            bad.write_bytes(bytes(b))
            got = count(bad)
            hit = next(((a, z) for a, z in blocks if a <= at < z), None)
            share = (hit[1] - hit[0]) / sum(z - a for a, z in blocks) if hit else 0.0  # frames in the hit block
            intact = total * (1 - share)
            kept.append(got / total)
            kept_intact.append(min(1.0, got / intact) if intact else 1.0)
    return {"kept": np.array(kept), "intact": np.array(kept_intact), "blocks": len(blocks), "total": total}


def long_logs(folder: Path) -> list[Path]:
    from rigreplay.replay.cli import main

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for suffix in (".blf", ".mcap"):
        log = folder / f"long_60s{suffix}"
        if not log.exists():
            args = ["simulate", "--tire", str(ROOT / "sample_logs/tires/tire2.toml"), "--rig",
                    str(ROOT / "sample_logs/rig.toml"), "-o", str(log), "--seed", "9"]
            for v0 in (10, 8, 12, 9, 11, 10, 8, 12, 9, 11):
                args += ["--v0-mps", str(v0)]
            assert main(args) == 0
        out.append(log)
    return out


# ---------------------------------------------------------------- the battery

ROWS = {  # category -> what it is (the item of the faults issues)
    "1 fifo": "a FIFO nobody writes named as a DBC / tire / map / manifest / log",
    "2 symlink loop": "batch over a glob or folder holding `loop -> .`",
    "3 silent server": "a log URL whose server accepts and never answers",
    "4 output=input": "an output that is one of the inputs",
    "5 full device": "a device or a full filesystem as the output",
    "6 cut text logs": "candump cut mid-line, ASC zeroed block / cut",
    "7 timestamps": "NaN / inf / stepping back / years away, every format",
    "8 dbc scale 0": "a DBC signal with scale 0",
    "10 http": "logs by http URL (local server), network failures",
    "11 remote paths": "a remote manifest naming absolute / climbing paths",
    "12 mcap 2^63": "an MCAP message at log time 2^63 ns",
    "13 one bad byte": "a flipped ASC byte, a CSV row with nan data / inf dlc",
    "14 batch -o DIR": "batch DIR -o DIR",
    "15 parameters": "parameters far outside a tire's",
    "16 huge / device": "/dev/zero or a 17 MB file as a parameter file, map, DBC",
    "other": "--debug after the command, a signal CSV as a log, --workers, empty batch",
    "17 memory": "export of hour-long logs in <= 1 GB",
}
COLUMNS = ("cases", "clean err", "correct", "wrong ok", "hangs", "internal", "data lost", "destroyed")
SAMPLES = ROOT / "sample_logs"
TIMEOUT_S = 90


class Case:
    """One hostile run: ``argv`` for the CLI in ``cwd``; ``expect`` "error" (a clean error), "warn"
    (exit 0 with a warning), "ok" (exit 0) or "any" (exit 0 with a warning, or a clean error);
    ``check(result)`` returns why data were lost (or None); ``watch``: inputs that must survive."""

    def __init__(self, row, name, argv, expect, *, check=None, watch=(), env=None, cwd=None, before=None):
        self.row, self.name, self.argv, self.expect = row, name, argv, expect
        self.check, self.watch, self.env, self.cwd, self.before = check, list(watch), env or {}, cwd, before


def _copy(d: Path, *names: str) -> Path:
    for name in names + ("rig.dbc", "rig.toml", "tires/tire1.toml", "tires/tire2.toml"):
        src = SAMPLES / name
        for f in (src, Path(str(src) + ".manifest.json")):
            if f.exists():
                (d / f.relative_to(SAMPLES)).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(f, d / f.relative_to(SAMPLES))
    return d / names[0] if names else d


def _manifest(log: Path, **changes) -> None:
    side = Path(str(log) + ".manifest.json")
    doc = json.loads(side.read_text()) if side.exists() else {"tire_file": "tires/tire1.toml", "rig_file": "rig.toml",
                                                              "dbc": "rig.dbc"}
    side.write_text(json.dumps(doc | changes))


def _frames_kept(out: Path, reference: int, share: float):
    def check(_res):
        import polars as pl

        if not out.exists():
            return "no output"
        got = pl.read_parquet(out).height
        return None if got >= share * reference else f"kept {got} of {reference} frames"
    return check


def stamp_time(line: str, new: str) -> str:
    """A text log's line (ASC, python-can CSV, candump) with its timestamp replaced by ``new``."""
    if "," in line:
        return new + line[line.index(","):]
    if line.startswith("("):
        return f"({new})" + line[line.index(")") + 1:]
    return re.sub(r"^(\s*)\S+", lambda m: m.group(1) + new, line, count=1)


def _text_cases(root: Path) -> list[Case]:
    """Items 6, 7, 13: damaged text logs, decoded as frames (and as the recording)."""
    import can

    from rigreplay.decoders.can_frames import read_frames

    d = root / "text"
    _copy(d, "tire1_v10.asc", "tire1_v10.log")
    with can.Logger(str(d / "t.csv")) as w:
        for m in can.LogReader(str(SAMPLES / "tire1_v10.log")):
            w.on_message_received(m)
    n = read_frames(SAMPLES / "tire1_v10.log").height
    cases = []
    raw = (SAMPLES / "tire1_v10.log").read_bytes()
    for share in (0.01, 0.10, 0.25):
        log = d / f"cut{int(share * 100)}.log"
        log.write_bytes(raw[: int(len(raw) * share)])
        cases.append(Case("6 cut text logs", log.name, ["decode", str(log), "--dbc", str(d / "rig.dbc"), "--table",
                                                        "frames", "-o", str(log) + ".parquet"], "warn",
                          check=_frames_kept(Path(str(log) + ".parquet"), raw[: int(len(raw) * share)].count(b"\n"),
                                             0.999)))
    asc = (SAMPLES / "tire1_v10.asc").read_bytes()
    for name, data, share in (("zeroed.asc", asc[:300000] + bytes(4096) + asc[304096:], 0.98),
                              ("cut.asc", asc[: len(asc) // 3], 0.33 - 0.01),
                              ("flip.asc", asc[:20063] + bytes([asc[20063] ^ 0xFF]) + asc[20064:], 0.99)):
        (d / name).write_bytes(data)
        row = "13 one bad byte" if name == "flip.asc" else "6 cut text logs"
        cases.append(Case(row, name, ["decode", str(d / name), "--dbc", str(d / "rig.dbc"), "--table", "frames",
                                      "-o", str(d / name) + ".parquet"], "warn",
                          check=_frames_kept(Path(str(d / name) + ".parquet"), n, share)))
    lines = (d / "t.csv").read_text().splitlines(True)
    for kind, col, value in (("nan_data", -1, "nan\n"), ("inf_dlc", 5, "inf")):
        bad = list(lines)
        parts = bad[len(bad) // 2].split(",")
        parts[col] = value
        bad[len(bad) // 2] = ",".join(parts)
        log = d / f"{kind}.csv"
        log.write_text("".join(bad))
        cases.append(Case("13 one bad byte", log.name, ["decode", str(log), "--dbc", str(d / "rig.dbc"), "--table",
                                                        "frames", "-o", str(log) + ".parquet"], "warn",
                          check=_frames_kept(Path(str(log) + ".parquet"), n, 0.999)))
    for fmt in ("asc", "csv", "log"):
        src = (d / "t.csv") if fmt == "csv" else SAMPLES / f"tire1_v10.{fmt}"
        epoch = fmt != "asc"
        for kind, new, k in (("nan", "nan", 1), ("inf", "inf", 1), ("back", "1793699000.0" if epoch else "1.0", 40),
                             ("years", "2793700000.0" if epoch else "99999999.0", 3)):
            src_lines = src.read_text().splitlines(True)
            i = len(src_lines) // 2
            src_lines[i:i + k] = [stamp_time(x, new) for x in src_lines[i:i + k]]
            log = d / f"ts_{kind}.{fmt}"
            log.write_text("".join(src_lines))
            _manifest(log)
            for command in ("decode", "analyze"):
                argv = [command, str(log)] + (["-o", str(log) + ".parquet"] if command == "decode" else ["--json"])
                cases.append(Case("7 timestamps", f"{log.name} {command}", argv, "warn", check=_duration_ok(command)))
    return cases


def _duration_ok(command):
    def check(res):
        if command == "analyze":
            d = json.loads(res.stdout)["duration_s"]
            return None if d < 20 else f"duration_s {d:g}"
        m = re.search(r"\(([0-9.e+]+) s\)", res.stdout)
        return None if m and float(m.group(1)) < 20 else f"decoded span {m.group(1) if m else '?'} s"
    return check


def _side_file_cases(root: Path) -> list[Case]:
    """Items 1, 8, 15, 16: FIFOs, devices, huge files, bad DBCs and parameter files."""
    d = root / "side"
    log = _copy(d, "tire2_v10.blf")
    os.mkfifo(d / "pipe")
    with open(d / "huge.toml", "wb") as f:
        f.truncate(17 << 20)
    cases = []
    for flag, what in (("--dbc", "DBC"), ("--tire", "tire"), ("--channels", "map")):
        cases.append(Case("1 fifo", f"{what} FIFO", ["analyze", str(log), flag, str(d / "pipe")], "error"))
        cases.append(Case("16 huge / device", f"{what} /dev/zero", ["analyze", str(log), flag, "/dev/zero"], "error"))
        cases.append(Case("16 huge / device", f"{what} 17 MB", ["analyze", str(log), flag, str(d / "huge.toml")], "error"))
    for command in ("analyze", "decode"):
        m = _copy(d / f"m_{command}", "tire2_v10.blf")
        os.mkfifo(m.parent / "pipe.dbc")
        _manifest(m, dbc="pipe.dbc")
        argv = [command, str(m)] + (["-o", str(m) + ".parquet"] if command == "decode" else [])
        cases.append(Case("1 fifo", f"manifest dbc FIFO {command}", argv, "error"))
    z = _copy(d / "zero", "tire2_v10.blf")
    _manifest(z, tire_file="/dev/zero")
    cases.append(Case("16 huge / device", "manifest tire_file=/dev/zero", ["analyze", str(z)], "error",
                      env={"RIGREPLAY_ULIMIT_V": str(4 << 30)}))
    os.mkfifo(d / "pipe.blf")
    cases.append(Case("1 fifo", "log FIFO", ["decode", str(d / "pipe.blf"), "--dbc", str(d / "rig.dbc"), "-o",
                                             str(d / "p.parquet")], "error"))
    mf = _copy(d / "mf", "tire2_v10.blf")
    os.mkfifo(Path(str(mf) + ".manifest.json.tmp"))
    Path(str(mf) + ".manifest.json").unlink()
    os.rename(Path(str(mf) + ".manifest.json.tmp"), Path(str(mf) + ".manifest.json"))
    cases.append(Case("1 fifo", "manifest FIFO", ["analyze", str(mf)], "error"))
    s0 = _copy(d / "scale0", "tire2_v10.blf")
    (s0.parent / "rig.dbc").write_text((SAMPLES / "rig.dbc").read_text().replace("(0.01,0) [0|655.35] \"km/h\"",
                                                                                  "(0,0) [0|655.35] \"km/h\""))
    cases.append(Case("8 dbc scale 0", "decode", ["decode", str(s0), "-o", str(s0) + ".parquet"], "error"))
    cases.append(Case("8 dbc scale 0", "analyze", ["analyze", str(s0)], "error"))
    tire1 = (SAMPLES / "tires/tire1.toml").read_text()
    for key, value in (("jr_kgm2", "1e-300"), ("jr_kgm2", "1e300"), ("kt_nm_per_rad", "1e300"),
                       ("ct_nms_per_rad", "1e300")):
        t = d / f"{key}_{value}.toml"
        t.write_text(re.sub(rf"^{key} = .*$", f"{key} = {value}", tire1, flags=re.M))
        cases.append(Case("15 parameters", f"{key}={value} analyze", ["analyze", str(SAMPLES / "tire1_v10.asc"),
                                                                      "--tire", str(t)], "error"))
        cases.append(Case("15 parameters", f"{key}={value} bifurcation", ["bifurcation", "--tire", str(t), "--rig",
                                                                          str(SAMPLES / "rig.toml")], "error"))
    r = d / "kst.toml"
    r.write_text((SAMPLES / "rig.toml").read_text().replace("kst_nm_per_rad = 9400.0", "kst_nm_per_rad = 1e300"))
    cases.append(Case("15 parameters", "kst=1e300 bifurcation", ["bifurcation", "--tire", str(SAMPLES /
                                                                 "tires/tire2.toml"), "--rig", str(r)], "error"))
    return cases


def _output_cases(root: Path) -> list[Case]:
    """Items 2, 4, 5, 14 and the batch / CLI ones: outputs and what a batch reads."""
    d = root / "out"
    log = _copy(d / "logs", "tire1_v10.log")
    logs = log.parent
    (logs / "loop").symlink_to(".")
    cases = [Case("2 symlink loop", "glob **", ["batch", f"{logs}/**/*.log", "-o", str(d / "b1"), "--json",
                                                "--no-progress", "--workers", "1"], "ok", check=_one_row),
             Case("2 symlink loop", "folder", ["batch", str(logs), "-o", str(d / "b2"), "--json", "--no-progress",
                                               "--workers", "1"], "ok", check=_one_row)]
    frames = d / "frames.csv"
    cases.append(Case("4 output=input", "decode LOG.csv -o LOG.csv", ["decode", str(frames), "-o", str(frames)],
                      "error", watch=[frames], before=lambda: _frames_csv(frames)))
    cases.append(Case("4 output=input", "decode -o the DBC", ["decode", str(log), "-o", str(logs / "rig.dbc")],
                      "error", watch=[logs / "rig.dbc"]))
    cases.append(Case("4 output=input", "batch DIR -o DIR", ["batch", str(logs), "-o", str(logs), "--no-progress"],
                      "error", watch=[log, logs / "rig.dbc"]))
    cases.append(Case("14 batch -o DIR", "batch DIR -o DIR --json", ["batch", str(logs), "-o", str(logs), "--json",
                                                                      "--no-progress"], "error", watch=[log]))
    tire = logs / "tires/tire1.toml"
    cases.append(Case("4 output=input", "fit -o T.toml", ["fit", str(log), "--tire", str(tire), "--rig",
                                                          str(logs / "rig.toml"), "-o", str(tire)], "error", watch=[tire]))
    cases.append(Case("5 full device", "decode -o /dev/full", ["decode", str(log), "-o", "/dev/full"], "error"))
    cases.append(Case("5 full device", "export -o /dev/full.rrd", ["export", str(log), "-o", "/dev/full"], "error"))
    disk = d / "disk"
    disk.mkdir()
    if os.geteuid() == 0 and subprocess.run(["mount", "-t", "tmpfs", "-o", "size=128k", "tmpfs", str(disk)],
                                            capture_output=True).returncode == 0:
        MOUNTS.append(disk)
        big = SAMPLES / "tire2_two_events.blf"
        for out in ("full.parquet", "full.csv", "full.rrd"):
            cases.append(Case("5 full device", f"tmpfs {out}", ["export" if out.endswith(".rrd") else "decode",
                                                                str(big), "-o", str(disk / out)], "error",
                              check=lambda _r: "a partial file left" if os.listdir(disk) else None))
    else:
        print("(5 full device: no tmpfs here: not root or no mount; the device cases only)")
    (d / "empty").mkdir()
    cases += [Case("other", "batch empty folder", ["batch", str(d / "empty"), "-o", str(d / "b3")], "error",
                   check=lambda _r: "outputs written" if (d / "b3").exists() else None),
              Case("other", "batch glob of nothing", ["batch", f"{d}/nowhere/**/*.blf", "-o", str(d / "b4")], "error"),
              Case("other", "--debug after the command", ["export", str(d / "nope.blf"), "-o", str(d / "x.rrd"),
                                                          "--debug"], "error", check=_traceback_shown),
              Case("other", "--workers 0", ["batch", str(log), "-o", str(d / "b5"), "--workers", "0"], "error"),
              Case("other", "--workers -3", ["batch", str(log), "-o", str(d / "b6"), "--workers", "-3"], "error")]
    sig = d / "signals.csv"
    cases.append(Case("other", "a signal CSV as a log", ["decode", str(sig), "--dbc", str(logs / "rig.dbc"), "-o",
                                                         str(d / "s.parquet")], "error",
                      before=lambda: _signal_csv(sig), check=lambda r: "unpack" in r.stderr and "says unpack" or None))
    return cases


MOUNTS: list[Path] = []


def _frames_csv(path: Path) -> None:
    from rigreplay.replay.cli import main

    assert main(["decode", str(SAMPLES / "tire1_v10.log"), "--table", "frames", "-o", str(path)]) == 0
    shutil.copy(SAMPLES / "tire1_v10.log.manifest.json", str(path) + ".manifest.json")
    for f in ("rig.dbc", "rig.toml"):
        shutil.copy(SAMPLES / f, path.parent / f)


def _signal_csv(path: Path) -> None:
    from rigreplay.replay.cli import main

    assert main(["decode", str(SAMPLES / "tire2_v10.blf"), "-o", str(path)]) == 0


def _one_row(res):
    rows = json.loads(res.stdout)["rows"]  # (batch --json: the logs and the table's rows)
    return None if len({r["file"] for r in rows}) == 1 else f"{len(rows)} rows for one log"


def _traceback_shown(res):
    return None if "Traceback" in res.stderr else "no traceback with --debug after the command"


def mcap_with_a_huge_time(src: Path, dst: Path, *, index: int = 5) -> None:
    """``src`` rewritten to ``dst`` with message ``index`` at log time 2^63 ns (an int64's edge)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(src, "rb") as f, open(dst, "wb") as g:
        r, w = make_reader(f), Writer(g)
        w.start()
        s = r.get_summary()
        schemas = {sid: w.register_schema(sc.name, sc.encoding, sc.data) for sid, sc in s.schemas.items()}
        chans = {cid: w.register_channel(c.topic, c.message_encoding, schemas.get(c.schema_id, 0), c.metadata)
                 for cid, c in s.channels.items()}
        for m in r.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        for i, (_, c, m) in enumerate(r.iter_messages(log_time_order=False)):
            w.add_message(chans[c.id], 2**63 if i == index else m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()


def _mcap_cases(root: Path) -> list[Case]:
    """Item 12 (and 7 for MCAP): one message at log time 2^63 ns."""
    d = root / "mcap"
    _copy(d, "tire2_v10.blf")
    log = d / "huge_time.mcap"
    mcap_with_a_huge_time(SAMPLES / "tire2_v10.mcap", log)
    rrd = d / "huge.rrd"
    return [Case("12 mcap 2^63", "analyze", ["analyze", str(log), "--json"], "warn", check=_duration_ok("analyze")),
            Case("12 mcap 2^63", "decode", ["decode", str(log), "-o", str(d / "h.parquet")], "warn",
                 check=_duration_ok("decode")),
            Case("12 mcap 2^63", "export", ["export", str(log), "-o", str(rrd)], "warn", check=lambda _r: _verify(rrd)),
            Case("7 timestamps", "mcap 2^63 decode", ["decode", str(log), "-o", str(d / "h2.parquet")], "warn",
                 check=_duration_ok("decode"))]


def _verify(rrd: Path):
    exe = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    done = subprocess.run([exe, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    return None if done.returncode == 0 else f"rrd verify: {done.stderr.strip().splitlines()[-1:]}"


def _http_cases(root: Path, servers: list) -> list[Case]:
    """Items 3, 10, 11: a local http server (127.0.0.1) and a socket that never answers."""
    import functools
    import socket
    import threading
    from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

    site = root / "site"
    _copy(site, "tire2_v10.blf", "tire2_v10.mcap")
    abs_site = root / "abs_site"
    _copy(abs_site, "tire2_v10.blf")
    _manifest(abs_site / "tire2_v10.blf", tire_file=str(site / "tires/tire2.toml"), dbc="../site/rig.dbc")

    class Quiet(SimpleHTTPRequestHandler):
        def log_message(self, *a):
            pass

    class Server(ThreadingHTTPServer):
        def handle_error(self, request, client_address):  # a client that hung up: not the bench's business
            pass

    urls = []
    for folder in (site, abs_site):
        srv = Server(("127.0.0.1", 0), functools.partial(Quiet, directory=str(folder)))
        threading.Thread(target=srv.serve_forever, daemon=True).start()
        servers.append(srv)
        urls.append(f"http://127.0.0.1:{srv.server_address[1]}")
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(64)  # accepts (the kernel's backlog) and never answers
    servers.append(silent)
    free = socket.socket()
    free.bind(("127.0.0.1", 0))
    refused = free.getsockname()[1]
    free.close()
    home = {"HOME": str(root / "home")}
    hang = f"http://127.0.0.1:{silent.getsockname()[1]}/x.blf"
    return [Case("3 silent server", "analyze --timeout 2", ["analyze", hang, "--timeout", "2"], "error", env=home),
            Case("3 silent server", "decode --timeout 2", ["decode", hang, "-o", str(root / "h.parquet"),
                                                           "--timeout", "2"], "error", env=home),
            Case("10 http", "analyze blf", ["analyze", f"{urls[0]}/tire2_v10.blf"], "ok", env=home),
            Case("10 http", "analyze mcap (tire_file in its metadata)", ["analyze", f"{urls[0]}/tire2_v10.mcap"], "ok",
                 env=home),
            Case("10 http", "decode", ["decode", f"{urls[0]}/tire2_v10.blf", "-o", str(root / "http.parquet")], "ok",
                 env=home),
            Case("10 http", "404", ["analyze", f"{urls[0]}/nope.blf"], "error", env=home,
                 check=lambda r: None if "HTTP 404" in r.stderr else "does not say 404"),
            Case("10 http", "refused port", ["analyze", f"http://127.0.0.1:{refused}/x.blf"], "error", env=home,
                 check=lambda r: None if "refused" in r.stderr else "does not say refused"),
            Case("11 remote paths", "absolute tire_file, '..' dbc", ["analyze", f"{urls[1]}/tire2_v10.blf"], "error",
                 env=home, check=lambda r: None if "not a file beside the log" in r.stderr else "read them")]


def run_case(case: Case, workdir: Path) -> tuple[str, str]:
    """(the column the case lands in, a note) — one subprocess of the CLI, bounded."""
    digests = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in case.watch if p.exists()}
    env = {**os.environ, **case.env, "PYTHONWARNINGS": "ignore::DeprecationWarning"}
    limit = env.pop("RIGREPLAY_ULIMIT_V", None)

    def pre():
        if limit:
            resource.setrlimit(resource.RLIMIT_AS, (int(limit), int(limit)))

    try:
        res = subprocess.run([sys.executable, "-m", "rigreplay.replay.cli", *case.argv], capture_output=True, text=True,
                             timeout=TIMEOUT_S, env=env, cwd=case.cwd or workdir, preexec_fn=pre, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return "hangs", f"killed after {TIMEOUT_S} s"
    destroyed = [str(p) for p, h in digests.items() if not p.exists() or hashlib.sha256(p.read_bytes()).hexdigest() != h]
    if destroyed:
        return "destroyed", ", ".join(destroyed)
    err_lines = [x for x in res.stderr.splitlines() if x.startswith("error: ")]
    if "internal error" in res.stderr or ("Traceback" in res.stderr and "--debug" not in case.argv) \
            or res.returncode not in (0, 1, 2, 3, 4):
        return "internal", (err_lines or res.stderr.strip().splitlines()[-1:] or [f"rc {res.returncode}"])[0][:160]
    if res.returncode == 0:
        warned = "warning:" in res.stderr
        if case.expect == "error" or (case.expect == "warn" and not warned):
            return "wrong ok", "exit 0" + ("" if warned else " without a warning")
        lost = case.check(res) if case.check else None
        return ("data lost", lost) if lost else ("correct", "")
    if len(err_lines) != 1:
        return "internal", f"rc {res.returncode} without a one-line error: {res.stderr.strip()[-160:]}"
    if case.expect == "ok":  # a log that should have been read was not: what it holds is lost
        return "data lost", f"expected success: {err_lines[0][:160]}"
    lost = case.check(res) if case.check and case.expect == "error" else None
    return ("data lost", lost) if lost else ("clean err", err_lines[0][:120])


def battery_table(*, quick: bool, memory: bool, workdir: Path | None, rows: list[str] | None = None) -> bool:
    from concurrent.futures import ThreadPoolExecutor

    root = Path(tempfile.mkdtemp(prefix="rigreplay-faults-")) if workdir is None else workdir / "battery"
    if workdir is not None:
        shutil.rmtree(root, ignore_errors=True)  # (the cases make FIFOs and links: a fresh folder each run)
        root.mkdir(parents=True)
    servers: list = []
    try:
        cases = (_side_file_cases(root) + _output_cases(root) + _text_cases(root) + _mcap_cases(root)
                 + _http_cases(root, servers))
        if rows:  # rows by their number (or "other"), e.g. ["1", "3", "16"]
            cases = [c for c in cases if c.row.split()[0] in rows]
        if quick:
            seen: set[str] = set()
            cases = [c for c in cases if not (c.row in seen or seen.add(c.row))]
        for c in cases:
            if c.before is not None:
                c.before()
        with ThreadPoolExecutor(2) as pool:
            results = list(pool.map(lambda c: run_case(c, root), cases))
        if memory:
            m_cases, m_results = memory_cases(root)
            cases, results = cases + m_cases, results + m_results
    finally:
        for s in servers:
            if hasattr(s, "serve_forever"):
                s.shutdown()
                s.server_close()
            else:
                s.close()
        for m in MOUNTS:
            subprocess.run(["umount", str(m)], check=False)
    return print_battery(cases, results)


def print_battery(cases, results) -> bool:
    table = {row: dict.fromkeys(COLUMNS, 0) for row in ROWS}
    for c, (col, _) in zip(cases, results, strict=True):
        table[c.row]["cases"] += 1
        table[c.row][col] += 1
    print(f"{'row':18s} " + " ".join(f"{c:>9s}" for c in COLUMNS) + "   what")
    total = dict.fromkeys(COLUMNS, 0)
    for row, counts in table.items():
        if not counts["cases"]:
            continue
        for k in COLUMNS:
            total[k] += counts[k]
        print(f"{row:18s} " + " ".join(f"{counts[c]:9d}" for c in COLUMNS) + f"   {ROWS[row]}")
    print(f"{'total':18s} " + " ".join(f"{total[c]:9d}" for c in COLUMNS))
    bad = [(c, r) for c, r in zip(cases, results, strict=True) if r[0] not in ("clean err", "correct")]
    for c, (col, why) in bad:
        print(f"  {col}: [{c.row}] {c.name}: {why}")
    ok = not any(total[k] for k in ("wrong ok", "hangs", "internal", "destroyed"))
    print(f"target (no wrong success, hang, internal error or destroyed input): {'met' if ok else 'MISSED'}")
    return ok


def memory_cases(root: Path):
    """Item 17: peak memory (RSS) of ``analyze`` and ``export`` of an hour-long 10-test log, BLF and
    candump (simulated once into out/faults/)."""
    cache = ROOT / "out/faults"
    cache.mkdir(parents=True, exist_ok=True)
    cases, results = [], []
    for suffix in (".blf", ".log"):
        log = cache / f"hour{suffix}"
        if not log.exists():
            args = ["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"), "-o",
                    str(log), "--rest-s", "354", "--seed", "3"]
            for v0 in (10, 9, 8, 10, 9, 8, 10, 9, 8, 10):
                args += ["--v0-mps", str(v0)]
            subprocess.run([sys.executable, "-m", "rigreplay.replay.cli", *args], check=True, capture_output=True)
        peaks = {}
        for command in ("analyze", "export"):
            argv = [command, str(log)] + (["-o", str(root / f"hour{suffix}.rrd")] if command == "export" else [])
            code = ("import resource, sys; from rigreplay.replay.cli import main; rc = main(sys.argv[1:]); "
                    "print('peak_kb', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); sys.exit(rc)")
            res = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=900)
            peaks[command] = int(re.search(r"peak_kb (\d+)", res.stderr).group(1)) / 1e6 if res.returncode == 0 else None
        (root / f"hour{suffix}.rrd").unlink(missing_ok=True)
        ok = peaks["export"] is not None and peaks["export"] <= 1.0
        cases.append(Case("17 memory", f"hour{suffix}", [], "ok"))
        results.append(("correct" if ok else "data lost", f"peak GB: analyze {peaks['analyze']}, export {peaks['export']}"))
        print(f"17 memory: {log.name} ({log.stat().st_size / 1e6:.0f} MB): peak analyze {peaks['analyze']:.2f} GB, "
              f"export {peaks['export']:.2f} GB (target <= 1 GB)")
    return cases, results


def corruption_table(n: int) -> bool:
    rng = np.random.default_rng(0)
    logs = [ROOT / "sample_logs/tire2_v10.blf", ROOT / "sample_logs/tire2_v10.mcap"] + long_logs(ROOT / "out/faults")
    print(f"{'log':24s} {'frames':>7s} {'blocks':>6s}  kept of all: min / median / mean   kept of intact: min / median / mean")
    ok = True
    for log in logs:
        r = trial(log, n, rng)
        k, i = r["kept"], r["intact"]
        print(f"{log.name:24s} {r['total']:7d} {r['blocks']:6d}  {k.min():6.1%} / {np.median(k):6.1%} / {k.mean():6.1%}"
              f"          {i.min():6.1%} / {np.median(i):6.1%} / {i.mean():6.1%}")
        ok &= bool(np.mean(i >= 0.9) >= 0.9)
    print(f"target (>= 90 % of the intact frames kept in >= 90 % of the corruptions): {'met' if ok else 'MISSED'}")
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=40, help="corruptions per log (the corruption trial)")
    ap.add_argument("--battery", action="store_true", help="only the battery of hostile inputs")
    ap.add_argument("--corruption", action="store_true", help="only the single-point corruption trial")
    ap.add_argument("--quick", action="store_true", help="the battery: one case per row")
    ap.add_argument("--memory", action="store_true", help="the battery: add item 17 (peak memory, hour-long logs)")
    ap.add_argument("--rows", nargs="+", metavar="N", default=None,
                    help="the battery: only these rows, by number (\"other\" for the last), e.g. --rows 1 3 16")
    ap.add_argument("--workdir", type=Path, default=None, help="where the battery's cases are made (default: a temp dir)")
    args = ap.parse_args(argv)
    ok = True
    if not args.corruption:
        ok &= battery_table(quick=args.quick, memory=args.memory, workdir=args.workdir, rows=args.rows)
    if not args.battery:
        print()
        ok &= corruption_table(args.n)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
