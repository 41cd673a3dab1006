"""The long logs of ``bench_decode.py --only e2e`` (cached in bench/.cache/): a simulated 1-hour,
10-event BLF, and longer ones made from it by joining copies, and ``rigreplay analyze`` of each
against the targets of issue #25 (< 1 GB peak RSS, < 60 s wall).

Why joined copies, not a longer simulation: the simulator holds a whole recording's python-can
Messages in memory (a 10-hour log does not fit in 24 GB) and encodes each frame with cantools
(~70 M frames would take the better part of an hour even streamed); copies of the 1-hour log,
each shifted by ``HOUR_S``, are streamed message by message from python-can's BLFReader into its
BLFWriter in bounded memory (~8 minutes for 10 hours, once).
Usage: python bench/long_logs.py HOURS  (makes the log of HOURS hours if it is not cached)
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
HOUR_S = 3600.0  # each copy's shift: the 1-hour log lasts 3593.8 s, so copies meet after ~6 s at rest (a gap)
RIGREPLAY = [sys.executable, "-m", "rigreplay.replay.cli"]


def one_hour_log(cache: Path) -> Path:
    """A simulated rig log of an hour: ten braking tests, 354 s at rest after each (~6.9 M frames)."""
    path = cache / "tire2_1h_10events.blf"
    if not path.exists():
        samples = HERE.parent / "sample_logs"
        speeds = sum((["--v0-mps", str(v)] for v in (10, 9.5, 9, 8.5, 8) * 2), [])
        subprocess.run([*RIGREPLAY, "simulate", "--tire", str(samples / "tires/tire2.toml"), "--rig",
                        str(samples / "rig.toml"), "-o", str(path), "--rest-s", "354", *speeds], check=True)
    return path


def joined(source: Path, out: Path, copies: int) -> None:
    """``copies`` of the BLF ``source`` one after the other, copy k shifted by k * HOUR_S, streamed
    (one message at a time: memory does not grow with the log); written to a temporary name and
    renamed, so an interrupted run leaves no half log in the cache. The manifest is the source's
    (same folder: the same relative tire, rig and DBC files)."""
    import can

    tmp = out.with_name(out.name + ".part")
    with can.BLFWriter(str(tmp)) as writer:
        for k in range(copies):
            for msg in can.BLFReader(str(source)):
                msg.timestamp += k * HOUR_S
                writer.on_message_received(msg)
    tmp.replace(out)
    shutil.copyfile(f"{source}.manifest.json", f"{out}.manifest.json")


def long_log(cache: Path, hours: int = 1) -> Path:
    """The rig log of ``hours`` hours (10 braking tests an hour), made once and cached: the
    simulated hour, or that many copies of it joined (see the module doc; minutes)."""
    base = one_hour_log(cache)
    if hours == 1:
        return base
    path = cache / f"tire2_{hours}h_{10 * hours}events.blf"
    if not path.exists():
        joined(base, path, hours)
    return path


# the whole-log read of ``analyze`` (LogOptions(read="whole")): the "before" of the span read
WHOLE = """
import sys
from rigreplay.replay.logs import LogOptions, analyze_log, open_log
opt = LogOptions(read="whole")
print(len(open_log(sys.argv[1], opt).analysis().events))
"""


def bench_long_logs(cache: Path, child, *, hours_list=(1,), runs: int = 3) -> None:
    """``rigreplay analyze`` of the long logs of ``hours_list`` (read in their events' spans:
    replay/logs.py), ``runs`` times each as a whole process (``child``: wall s, peak RSS MB,
    stdout), best and median against the 1 GB / 60 s targets; the 1-hour one read whole too
    (before the span read; once). The peak is wait4's: the largest process of the command's tree
    (with 20 events or more a spawned worker analyzes events beside it, ~250 MB of its own)."""
    import statistics

    for hours in hours_list:
        path = long_log(cache, hours)
        got = [child([*RIGREPLAY, "analyze", str(path)]) for _ in range(runs)]
        walls, rsss = [g[0] for g in got], [g[1] for g in got]
        wall, rss = statistics.median(walls), statistics.median(rsss)
        ok = f"{'meets' if max(rsss) < 1024 else 'MISSES'} the 1 GB target, {'meets' if wall < 60 else 'MISSES'} the 60 s"
        print(f"analyze of a {hours}-hour, {10 * hours}-event log ({path.stat().st_size / 1e6:.0f} MB BLF), read in "
              f"its events' spans, {runs} runs: wall best {min(walls):.1f} s, median {wall:.1f} s; peak RSS best "
              f"{min(rsss):.0f} MB, median {rss:.0f} MB ({ok} target)")
        if hours == 1:
            wall, rss, _ = child([sys.executable, "-c", WHOLE, str(path)])
            print(f"  the same log read whole (before): {wall:.1f} s, peak RSS {rss:.0f} MB")


if __name__ == "__main__":
    print(long_log(HERE / ".cache", int(sys.argv[1])))
