"""``live`` on a loaded machine (issue #36, item 8): frames are stamped when the socket receives
them, so a busy receiver bunches them; the recording's v* must still be the played log's.

For each sample log: ``rigreplay live --record`` listens on python-can's udp_multicast while
``--busy N`` processes spin on every core (6 by default, on this 2-core machine), ``rigreplay
play`` sends the log in real time, and then ``analyze`` reads the played log and the recording
with the same files. Printed per log: the recording's ring-frame gaps (share < 0.1 ms, the
largest), the ``timestamps_jitter`` check if it fired, both v* and their difference; the target
is |difference| <= 0.05 m/s with the same status.

    .venv/bin/python bench/bench_live_loaded.py [--busy N] [--logs tire2_v10.blf ...] [--keep DIR]
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
S = ROOT / "sample_logs"
CLI = [sys.executable, "-m", "rigreplay.replay.cli"]
TARGET_MPS = 0.05
# the sample logs of the rig in sample_logs/rig.toml with their tire (the manifests say the same)
LOGS = {"tire2_v10.blf": "tire2.toml", "tire1_v10.asc": "tire1.toml", "tire2_two_events.blf": "tire2.toml"}


def busy(n: int) -> list[subprocess.Popen]:
    spin = "import os\nos.nice(0)\nwhile True: pass"
    return [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(n)]


def analyze(log: Path, tire: str) -> dict:
    r = subprocess.run([*CLI, "analyze", str(log), "--dbc", str(S / "rig.dbc"), "--tire", str(S / "tires" / tire),
                        "--rig", str(S / "rig.toml"), "--json"], capture_output=True, text=True, cwd=ROOT)
    if r.returncode not in (0, 4):
        raise RuntimeError(f"analyze {log.name}: {r.stderr.strip()[-300:]}")
    return json.loads(r.stdout)


def ring_gaps_ms(rec: Path) -> np.ndarray:
    import can
    import cantools

    db = cantools.database.load_file(str(S / "rig.dbc"))
    ring = next(m.frame_id for m in db.messages if any("ring" in s.name.lower() for s in m.signals))
    t = np.array([m.timestamp for m in can.LogReader(str(rec)) if m.arbitration_id == ring])
    return np.diff(t) * 1e3


def live_once(log: str, tire: str, folder: Path, port: int) -> Path:
    group = "239.74.163.23"
    bus = ["--interface", "udp_multicast", "--channel", group, "--bus-option", f"port={port}"]
    rec = folder / f"rec_{Path(log).stem}.blf"
    live = subprocess.Popen([*CLI, "live", *bus, "--dbc", str(S / "rig.dbc"), "--tire", str(S / "tires" / tire),
                             "--rig", str(S / "rig.toml"), "--record", str(rec), "--rrd", str(folder / "live.rrd")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = live.stdout.readline()
        if not line.startswith("listening on"):
            raise RuntimeError(f"live did not start: {line}{live.stderr.read()[-300:]}")
        time.sleep(1.0)
        played = subprocess.run([*CLI, "play", str(S / log), *bus], capture_output=True, text=True, cwd=ROOT)
        if played.returncode != 0:
            raise RuntimeError(f"play: {played.stderr.strip()[-300:]}")
        time.sleep(2.0)
        live.send_signal(signal.SIGTERM)
        live.communicate(timeout=120)
    finally:
        if live.poll() is None:
            live.kill()
    return rec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--busy", type=int, default=6, help="busy processes while live records (default 6)")
    ap.add_argument("--logs", nargs="*", default=list(LOGS))
    ap.add_argument("--keep", type=Path, help="keep the recordings in this folder")
    args = ap.parse_args(argv)
    ok = True
    print(f"live under {args.busy} busy processes on {os.cpu_count()} cores; target |v* recording - v* played| "
          f"<= {TARGET_MPS} m/s, same status")
    print(f"{'log':24s} {'gaps<0.1ms':>10s} {'max gap':>8s} {'played':>16s} {'recording':>16s} {'diff':>7s}  check")
    with tempfile.TemporaryDirectory() as tmp:
        if args.keep:
            args.keep.mkdir(parents=True, exist_ok=True)
            tmp = args.keep
        for k, log in enumerate(args.logs):
            tire = LOGS[log]
            hogs = busy(args.busy)
            try:
                rec = live_once(log, tire, Path(tmp), 43500 + os.getpid() % 1000 + k)
            finally:
                for h in hogs:
                    h.kill()
                    h.wait()
            gaps = ring_gaps_ms(rec)
            ref, got = analyze(S / log, tire), analyze(rec, tire)
            checks = {w["code"] for w in got["warnings"]}
            for e_ref, e_got in zip(ref["events"], got["events"], strict=False):
                a, b = e_ref["v_star_measured_mps"], e_got["v_star_measured_mps"]
                same = e_ref["v_star_measured_status"] == e_got["v_star_measured_status"]
                diff = (b - a) if a is not None and b is not None else float("nan")
                good = same and (a is None or abs(diff) <= TARGET_MPS)
                ok &= good
                print(f"{log:24s} {100 * np.mean(gaps < 0.1):9.0f}% {gaps.max():6.1f}ms "
                      f"{e_ref['v_star_measured_status'][:8]:>8s} {a or float('nan'):7.3f} "
                      f"{e_got['v_star_measured_status'][:8]:>8s} {b or float('nan'):7.3f} {diff:+7.3f}  "
                      f"{'timestamps_jitter' if 'timestamps_jitter' in checks else '-'}{'' if good else '  MISS'}")
            if len(ref["events"]) != len(got["events"]):
                ok = False
                print(f"{log:24s} events: played {len(ref['events'])}, recording {len(got['events'])}  MISS")
    print("meets the target" if ok else "MISSES the target")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
