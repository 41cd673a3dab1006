"""Decode a 1,000,000-frame rig log in BLF, ASC and candump: rigreplay (compiled frame parser +
vectorised DBC) against python-can's LogReader + cantools' decode_message per frame, in one run.

The logs are written once by python-can's own writers into bench/.cache/ (rig DBC messages at
the sample rig's rates, payloads from the simulator's encoder). Our peak memory is read from
a child process's max RSS (numba's arrays are not seen by tracemalloc).
Also MCAP with JSON messages (a 60 s simulated recording): rigreplay's reader, which parses a
channel's JSON payloads in one polars call, against mcap's reader + json.loads per message;
and MF4 (written by python-can's MF4Writer): ``rigreplay decode`` (the direct block reader +
vectorised DBC + Parquet) against asammdf's own extract_bus_logging with the same DBC + its save,
both as whole processes.
End to end (--only e2e): ``rigreplay decode`` of 1 M- and 10 M-frame logs (BLF, ASC, candump) as a child process
(process start, decoding, alignment and the Parquet write included; its own peak RSS from
wait4), against a child running python-can's reader + cantools per frame; and ``rigreplay
analyze`` of a simulated 1-hour, 10-event log and (--long-hours 1 10) a 10-hour, 100-event one (peak RSS,
wall; targets < 1 GB, < 60 s: bench/long_logs.py).
Usage: python bench/bench_decode.py [--frames N] [--only can|mcap|mf4|e2e] [--formats .blf ...] [--runs N]
       [--long-hours H ...] (--long-hours with no value: no long-log run)
"""
from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import best_of  # noqa: E402
from long_logs import bench_long_logs  # noqa: E402  (the 1-hour and longer logs: made there, cached)
DBC = HERE.parent / "sample_logs" / "rig.dbc"
FORMATS = (".blf", ".asc", ".log")


def make_log(path: Path, n_frames: int) -> None:
    import can
    import cantools

    db = cantools.database.load_file(str(DBC))
    rng = np.random.default_rng(1)
    rates = {"RingSensor": 1000, "WheelEncoder": 500, "DrumEncoder": 200, "LoadCell": 100, "Brake": 100,
             "RigStatus": 10}
    total = sum(rates.values())
    msgs = [db.get_message_by_name(k) for k in rates]
    pick = rng.choice(len(msgs), size=n_frames, p=np.array(list(rates.values())) / total)
    t = 1_793_700_000.0 + np.arange(n_frames) / total
    payloads = {}
    for m in msgs:  # a pool of real encodings per message
        pool = []
        for _ in range(64):
            values = {s.name: float(rng.uniform(max(s.minimum or 0, -5), min(s.maximum or 5, 5)))
                      for s in m.signals}
            if m.is_multiplexed():
                values = {"StatusMux": 0, "TestPhase": 3}
            pool.append(m.encode(values, strict=False))
        payloads[m.name] = pool
    tmp = path.with_suffix(path.suffix + ".part")
    with _logger(tmp, path.suffix) as log:
        for i in range(n_frames):
            m = msgs[pick[i]]
            log.on_message_received(can.Message(timestamp=float(t[i]), arbitration_id=m.frame_id,
                                                is_extended_id=m.is_extended_frame, channel=0,
                                                data=payloads[m.name][i % 64]))
    tmp.rename(path)


def _logger(tmp: Path, suffix: str):
    from can.io.logger import MESSAGE_WRITERS

    return MESSAGE_WRITERS[suffix](str(tmp))


def baseline(path: Path) -> tuple[float, int]:
    import can
    import cantools

    db = cantools.database.load_file(str(DBC))
    t0 = time.perf_counter()
    n = 0
    for m in can.LogReader(str(path)):
        with contextlib.suppress(KeyError):
            db.decode_message(m.arbitration_id, m.data)
        n += 1
    return time.perf_counter() - t0, n


OURS = """
import json, resource, sys, time
from rigreplay.decoders.can_frames import read_frames
from rigreplay.decoders.can_signals import decode_can, load_dbc
path, dbc = sys.argv[1], sys.argv[2]
db = load_dbc(dbc)
read_frames(path)  # compile / load numba caches outside the timing
best = 1e9
for _ in range(3):
    t0 = time.perf_counter()
    frames = read_frames(path)
    log = decode_can(frames, db, source=path)
    best = min(best, time.perf_counter() - t0)
rows = sum(f.height for f in log.messages.values())
print(json.dumps({"s": best, "frames": frames.height, "decoded": rows,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def mcap_json_log(cache: Path) -> Path:
    """A ~60 s recording (9 braking tests back to back) written by the rig simulator as MCAP/JSON."""
    path = cache / "rig_60s_json.mcap"
    if not path.exists():
        from rigreplay.replay.cli import main as cli

        samples = HERE.parent / "sample_logs"
        rc = cli(["simulate", "--tire", str(samples / "tires/tire2.toml"), "--rig", str(samples / "rig.toml"),
                  "-o", str(path), *sum((["--v0-mps", "10"] for _ in range(9)), [])])
        assert rc == 0
    return path


def bench_mcap_json(cache: Path) -> None:
    """rigreplay's MCAP reader (JSON parsed a channel at a time by polars) against mcap's reader
    with json.loads per message (mcap's decoder factory protocol), both to decoded messages."""
    import warnings

    from mcap.reader import make_reader

    from rigreplay.decoders.mcap_log import JsonDecoderFactory, read_mcap

    path = mcap_json_log(cache)

    def baseline():
        n = 0
        with open(path, "rb") as f:
            for _schema, _channel, _message, decoded in make_reader(
                    f, decoder_factories=[JsonDecoderFactory()]).iter_decoded_messages():
                n += decoded is not None
        return n

    def ours():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return sum(f.height for f in read_mcap(path).topics.values())

    t_base, n_base = best_of(baseline)
    t_ours, n_ours = best_of(ours)
    assert n_ours == n_base, (n_ours, n_base)
    ratio = t_base / t_ours
    print(f"mcap/json {n_base} messages: ours {t_ours:.2f} s ({n_ours / t_ours / 1e3:.0f} k msg/s), mcap reader + "
          f"json.loads {t_base:.2f} s ({n_base / t_base / 1e3:.0f} k msg/s): ratio {ratio:.1f}x "
          f"({'meets' if ratio >= 5 else 'MISSES'} the 5x target)")


def bench_mcap_arrays(cache: Path, encoding: str) -> None:
    """MCAP parsed as arrays (a 60 s recording): raw CAN frames (ROS 2 can_msgs/Frame, ``encoding``
    "can") or flat protobuf messages ("protobuf"), against mcap's reader with its decoder factory."""
    import warnings

    from mcap.reader import make_reader

    from rigreplay.decoders.mcap_log import decoder_factories, read_mcap

    path = cache / f"rig_60s_{encoding}.mcap"
    if not path.exists():
        from rigreplay.replay.cli import main as cli

        samples = HERE.parent / "sample_logs"
        assert cli(["simulate", "--tire", str(samples / "tires/tire2.toml"), "--rig", str(samples / "rig.toml"),
                    "-o", str(path), "--mcap-encoding", encoding, *sum((["--v0-mps", "10"] for _ in range(9)), [])]) == 0

    def baseline():
        n = 0
        with open(path, "rb") as f:
            for _s, _c, _m, decoded in make_reader(f, decoder_factories=decoder_factories()).iter_decoded_messages():
                n += decoded is not None
        return n

    def ours():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            log = read_mcap(path, with_can=True)
            return log.can_frames.height if encoding == "can" else sum(f.height for f in log.topics.values())

    t_base, n_base = best_of(baseline)
    t_ours, n_ours = best_of(ours)
    assert n_ours == n_base, (n_ours, n_base)
    ratio = t_base / t_ours
    what = "ros2 CAN frames" if encoding == "can" else "protobuf messages"
    print(f"mcap/{what} {n_base}: ours {t_ours:.3f} s, mcap reader + its decoder {t_base:.2f} s: ratio "
          f"{ratio:.1f}x ({'meets' if ratio >= 5 else 'MISSES'} the 5x target)")


# asammdf's own route from an MF4 of bus logging to decoded signals, as a whole process: open,
# extract_bus_logging with the DBC, write its result (an MF4, asammdf's own format)
ASAMMDF_E2E = """
import sys
from asammdf import MDF
with MDF(sys.argv[1]) as mdf:
    out = mdf.extract_bus_logging({"CAN": [(sys.argv[2], 0)]})
    out.save(sys.argv[3], overwrite=True)
    print(sum(len(g.channels) for g in out.groups))
    out.close()
"""


def bench_mf4(cache: Path, n_frames: int, *, runs: int = 5) -> None:
    """MF4 (python-can's MF4Writer), both as whole fresh processes: ``rigreplay decode`` (the
    direct block reader + the vectorised DBC + the Parquet write) against asammdf's
    ``MDF(path).extract_bus_logging({"CAN": [(dbc, 0)]})`` + writing its result. ``runs`` of each,
    interleaved (the machine is shared: best and median of each, and both ratios)."""
    path = cache / f"rig_{n_frames}.mf4"
    if not path.exists():
        t0 = time.perf_counter()
        make_log(path, n_frames)
        print(f"wrote {path.name} ({path.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t0:.0f} s")
    ours_out, theirs_out = cache / "mf4_e2e.parquet", cache / "mf4_e2e_asammdf.mf4"
    rigreplay = [sys.executable, "-m", "rigreplay.replay.cli", "decode", str(path), "--dbc", str(DBC),
                 "-o", str(ours_out)]
    asammdf = [sys.executable, "-c", ASAMMDF_E2E, str(path), str(DBC), str(theirs_out)]
    ours, theirs = [], []
    for _ in range(runs):
        ours.append(child(rigreplay)[0])
        theirs.append(child(asammdf)[0])
    ours_out.unlink(missing_ok=True)
    theirs_out.unlink(missing_ok=True)
    o_best, t_best, o_med, t_med = min(ours), min(theirs), float(np.median(ours)), float(np.median(theirs))
    ratio = o_best / t_best
    print(f".mf4  {n_frames} frames, whole processes ({runs} runs each): rigreplay decode best {o_best:.2f} s "
          f"(median {o_med:.2f}), asammdf extract_bus_logging + save best {t_best:.2f} s (median {t_med:.2f}): "
          f"ours/theirs {ratio:.2f} best, {o_med / t_med:.2f} median "
          f"({'meets' if ratio <= 0.7 else 'MISSES'} the 0.7x target)")


BASELINE_E2E = """
import contextlib, sys
import can, cantools
db = cantools.database.load_file(sys.argv[2])
n = 0
for m in can.LogReader(sys.argv[1]):
    with contextlib.suppress(KeyError):
        db.decode_message(m.arbitration_id, m.data)
    n += 1
print(n)
"""


# runs one command and says (on stderr) its wall time, peak RSS and exit code: started by this small
# process, the command's peak is its own (Linux keeps a process's RSS high-water mark across exec,
# and a child forked or vforked from this bench, which holds hundreds of MB by then, began with them)
LAUNCH = """
import json, os, subprocess, sys, time
t0 = time.perf_counter()
proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
out = proc.stdout.read()
_, status, usage = os.wait4(proc.pid, 0)
wall = time.perf_counter() - t0
sys.stdout.buffer.write(out)
print(json.dumps([wall, usage.ru_maxrss / 1024, os.waitstatus_to_exitcode(status)]), file=sys.stderr)
"""


def child(cmd: list[str]) -> tuple[float, float, str]:
    """(wall s, the child's own peak RSS MB, its stdout) of one command (``LAUNCH``)."""
    proc = subprocess.run([sys.executable, "-c", LAUNCH, *cmd], capture_output=True, text=True, check=True)
    wall, rss, code = json.loads(proc.stderr.strip().splitlines()[-1])
    assert code == 0, cmd
    return wall, rss, proc.stdout


def blf_floor(path: Path) -> tuple[float, float]:
    """(s to inflate every log container of a BLF, s for one copy of the inflated bytes): the
    physical floor of reading that file — no parse, no decode (best of three, in this process)."""
    import struct
    import zlib

    raw = path.read_bytes()
    base, container = struct.Struct("<4sHHLL"), struct.Struct("<H6xL4x")  # python-can's blf.py layouts
    pos = struct.unpack_from("<L", raw, 4)[0]  # the file header's size
    blobs = []
    while pos + base.size <= len(raw):
        sig, head, _, size, kind = base.unpack_from(raw, pos)
        if sig != b"LOBJ":
            break
        if kind == 10:  # LOG_CONTAINER
            method, _ = container.unpack_from(raw, pos + base.size)
            blobs.append((method, raw[pos + base.size + container.size:pos + size]))
        pos += size + size % 4
    t_inflate = t_copy = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        parts = [zlib.decompress(b) if m == 2 else b for m, b in blobs]
        t1 = time.perf_counter()
        one = bytearray(sum(len(x) for x in parts))
        at = 0
        for x in parts:
            one[at:at + len(x)] = x
            at += len(x)
        t2 = time.perf_counter()
        t_inflate, t_copy = min(t_inflate, t1 - t0), min(t_copy, t2 - t1)
        del parts, one
    return t_inflate, t_copy


def bench_end_to_end(cache: Path, *, long_hours=(1,), formats=FORMATS, runs: int = 3) -> None:
    """``rigreplay decode`` as whole processes, ``runs`` times (best, and the spread: the machine
    is shared), each file's python-can + cantools baseline between them (same load), and for a
    BLF the floor of the file (in this process, best of three)."""
    rigreplay = [sys.executable, "-m", "rigreplay.replay.cli"]
    out = cache / "e2e.parquet"
    for n in (1_000_000, 10_000_000):
        for suffix in formats:
            path = cache / f"rig_{n}{suffix}"
            if not path.exists():
                make_log(path, n)
            cmd = [*rigreplay, "decode", str(path), "--dbc", str(DBC), "-o", str(out)]
            child(cmd)  # warm-up: numba's cache, the page cache
            runs_s = [child(cmd)[:2] for _ in range(runs - 1)]
            base, _, got = child([sys.executable, "-c", BASELINE_E2E, str(path), str(DBC)])
            runs_s.append(child(cmd)[:2])
            assert int(got) == n
            ours = min(runs_s)
            walls = sorted(w for w, _ in runs_s)
            spread = f"best of {len(walls)}, {walls[0]:.2f}..{walls[-1]:.2f} s"
            ratio = base / ours[0]
            # the 10x target is set at 10 M frames; at 1 M the process start (imports, numba) dominates
            verdict = (f"{'meets' if ratio >= 10 else 'MISSES'} the 10x target" if n >= 10_000_000
                       else "the 10x target is set at 10 M frames")
            print(f"decode {n / 1e6:.0f} M-frame {suffix:4s} end to end: rigreplay decode {ours[0]:.2f} s ({spread}; "
                  f"peak RSS {max(r for _, r in runs_s):.0f} MB, "
                  f"{'meets' if max(r for _, r in runs_s) < 1024 else 'MISSES'} the 1 GB target), python-can+cantools "
                  f"per frame {base:.1f} s: ratio {ratio:.1f}x ({verdict})", flush=True)
            if suffix == ".blf":
                inflate, copy = blf_floor(path)
                floor = inflate + copy
                target = (f"{'meets' if ours[0] <= 3 * floor else 'MISSES'} the 3x-floor target (<= {3 * floor:.2f} s); "
                          f"{'meets' if ratio >= 15 else 'MISSES'} the 15x target (<= {base / 15:.2f} s)"
                          if n >= 10_000_000 else f"{'meets' if ours[0] <= 1.0 else 'MISSES'} the 1.0 s target")
                print(f"  floor of that file: inflate {inflate:.2f} s + one copy {copy:.2f} s = {floor:.2f} s; "
                      f"decode = {ours[0] / floor:.1f}x the floor ({target})", flush=True)
    out.unlink(missing_ok=True)
    if long_hours:
        bench_long_logs(cache, child, hours_list=long_hours)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--only", choices=("can", "mcap", "mf4", "e2e"), default=None,
                    help="only the CAN logs (BLF, ASC, candump), only MCAP/JSON, only MF4, or only the end-to-end "
                         "decode/analyze runs (peak RSS)")
    ap.add_argument("--long-hours", type=int, nargs="*", default=[1], metavar="H",
                    help="with e2e: the long logs to analyze, in hours (default 1; longer ones are copies of the "
                         "1-hour log joined, made once in minutes: bench/long_logs.py)")
    ap.add_argument("--formats", nargs="*", default=list(FORMATS), choices=FORMATS, metavar="SUFFIX",
                    help="with e2e: the CAN formats to decode (default: .blf .asc .log)")
    ap.add_argument("--runs", type=int, default=3, help="with e2e: runs of each decode (best and spread)")
    args = ap.parse_args()
    cache = HERE / ".cache"
    cache.mkdir(exist_ok=True)
    if args.only in (None, "e2e"):
        bench_end_to_end(cache, long_hours=tuple(args.long_hours), formats=tuple(args.formats), runs=args.runs)
    if args.only in (None, "mcap"):
        bench_mcap_json(cache)
        bench_mcap_arrays(cache, "can")
        bench_mcap_arrays(cache, "protobuf")
    if args.only in (None, "mf4"):
        bench_mf4(cache, args.frames)
    if args.only in ("mcap", "mf4", "e2e"):
        return
    for suffix in FORMATS:
        path = cache / f"rig_{args.frames}{suffix}"
        if not path.exists():
            t0 = time.perf_counter()
            make_log(path, args.frames)
            print(f"wrote {path.name} ({path.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t0:.0f} s")
        res = json.loads(subprocess.run([sys.executable, "-c", OURS, str(path), str(DBC)], check=True,
                                        capture_output=True, text=True).stdout)
        base_s, base_n = baseline(path)
        assert res["frames"] == base_n == args.frames, (res, base_n)
        ours_fps, base_fps = res["frames"] / res["s"], base_n / base_s
        verdict = "meets" if ours_fps / base_fps >= 10 else "MISSES"
        print(f"{suffix:5s} ours {ours_fps / 1e6:.2f} M frames/s ({res['s']:.2f} s, peak RSS {res['rss_mb']:.0f} MB), "
              f"python-can+cantools {base_fps / 1e6:.3f} M frames/s ({base_s:.2f} s): "
              f"ratio {ours_fps / base_fps:.1f}x ({verdict} the 10x target)")


if __name__ == "__main__":
    main()
