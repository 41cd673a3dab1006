"""``rigreplay inspect`` of a 10 M-frame BLF (bench_decode's log: the sample rig's messages at their
rates, written by python-can's BLFWriter into bench/.cache/), as a child process: wall time (process
start, reading, decoding every signal of every message, the statistics and the table included) and
its own peak RSS (from wait4, as bench_decode does), against the targets: < 10 s and < 1 GB. Also
with --propose-map (that log holds no braking test: the proposal only reads the traces).

--long adds bench_decode's simulated hour of rig logging (ten braking tests, ~7 M frames): there the
decimated traces are too coarse for the lock, so the proposal re-reads the first test at full rate;
it must propose the sample rig's default map.
Usage: python bench/bench_inspect.py [--frames N] [--long]
"""
from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_decode import DBC, child, long_log, make_log  # noqa: E402

TARGET_S, TARGET_MB = 10.0, 1024.0


def _roles(path: Path) -> dict[str, str]:
    doc = tomllib.loads(path.read_text())
    return {r: s["sources"][0]["signal"] for r, s in doc["roles"].items()
            if s["sources"] and "signal" in s["sources"][0]}


def _report(what: str, wall: float, rss: float) -> None:
    ok = wall < TARGET_S and rss < TARGET_MB
    print(f"{what}: {wall:.1f} s, peak RSS {rss:.0f} MB ({'meets' if ok else 'MISSES'} the targets: "
          f"< {TARGET_S:.0f} s, < {TARGET_MB / 1024:.0f} GB)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=10_000_000)
    ap.add_argument("--long", action="store_true", help="also the simulated 1-hour, 10-test log (made once)")
    args = ap.parse_args()
    cache = HERE / ".cache"
    cache.mkdir(exist_ok=True)
    path = cache / f"rig_{args.frames}.blf"
    if not path.exists():
        make_log(path, args.frames)
    rigreplay = [sys.executable, "-m", "rigreplay.replay.cli", "inspect", str(path), "--dbc", str(DBC)]
    child(rigreplay)  # numba's caches loaded once, outside the timing
    wall, rss = min(child(rigreplay)[:2] for _ in range(2))
    _report(f"inspect of a {args.frames / 1e6:.0f} M-frame BLF ({path.stat().st_size / 1e6:.0f} MB)", wall, rss)
    out = cache / "inspect_map.toml"
    wall, rss, _ = child([*rigreplay, "--propose-map", str(out)])
    _report("  the same with --propose-map", wall, rss)
    if args.long:
        log = long_log(cache)
        wall, rss, _ = child([sys.executable, "-m", "rigreplay.replay.cli", "inspect", str(log), "--dbc", str(DBC),
                              "--propose-map", str(out)])
        default = _roles(HERE.parent / "decoders" / "default_channels.toml")
        same = _roles(out) == default
        _report(f"inspect --propose-map of a 1-hour, 10-test log ({log.stat().st_size / 1e6:.0f} MB BLF)", wall, rss)
        print(f"  its proposal {'equals' if same else 'DIFFERS from'} the sample rig's default map")
    out.unlink(missing_ok=True)


if __name__ == "__main__":
    main()
