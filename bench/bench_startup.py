"""Start-up: the wall time of each command as a user runs it (a fresh process each time, the
``rigreplay`` console script beside this Python), with baselines from the same run.

Rows: ``python -c pass`` and ``python -c "import cantools"`` (the interpreter, and the one
library every CAN command needs), ``rigreplay --help``, ``rigreplay analyze`` of the sample log,
and ``rigreplay decode`` of a 1 M-frame BLF to Parquet (written once into bench/.cache/ by
bench_decode.make_log). Each is run ``--repeat`` times after one warm-up run (numba's cache and
the OS page cache filled); the table gives the best and the median wall time and the child's
CPU time (user + sys, from wait4) of the best run: on a shared machine the best run is the one
least disturbed. Targets (issue #25): analyze <= 1.5 s, decode of 1 M frames <= 1.0 s.

``--compare DIR`` runs each rigreplay row also from another source tree (``DIR`` on PYTHONPATH,
holding ``rigreplay/{models,decoders,replay}``, e.g. links into a ``git archive`` of an older
commit), the two alternating run by run so that both see the same load: a before/after table.

Usage: python bench/bench_startup.py [--repeat N] [--only NAME ...] [--compare DIR]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
CACHE = HERE / ".cache"
DBC = ROOT / "sample_logs" / "rig.dbc"
SAMPLE = ROOT / "sample_logs" / "tire2_v10.blf"
RIGREPLAY = str(Path(sys.executable).with_name("rigreplay"))
TARGETS_S = {"analyze": 1.5, "decode 1M": 1.0}


def run_once(cmd: list[str], env: dict | None = None) -> tuple[float, float]:
    """(wall s, the child's user + sys CPU s) of one run; the command must succeed."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=ROOT, env=env)
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {err.decode(errors='replace')[-500:]}")
    return wall, usage.ru_utime + usage.ru_stime


def one_million_frame_log() -> Path:
    path = CACHE / "rig_1000000.blf"
    if not path.exists():
        from bench_decode import make_log

        CACHE.mkdir(exist_ok=True)
        make_log(path, 1_000_000)
    return path


def commands(out: Path) -> dict[str, list[str]]:
    py = sys.executable
    return {
        "python -c pass": [py, "-c", "pass"],
        "python -c 'import cantools'": [py, "-c", "import cantools"],
        "rigreplay --help": [RIGREPLAY, "--help"],
        "analyze": [RIGREPLAY, "analyze", str(SAMPLE)],
        "decode 1M": [RIGREPLAY, "decode", str(one_million_frame_log()), "--dbc", str(DBC), "-o", str(out)],
    }


def variants(name: str, cmd: list[str], compare: str | None) -> dict[str, tuple[list[str], dict]]:
    """The row's command, and with ``compare`` the same from that tree (as ``python -m``)."""
    out = {name: (cmd, dict(os.environ))}
    if compare and cmd[0] == RIGREPLAY:
        env = {**os.environ, "PYTHONPATH": compare}
        out["  same, --compare tree"] = ([sys.executable, "-m", "rigreplay.replay.cli", *cmd[1:]], env)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", nargs="*", default=None, help="row names (as in the table) to run")
    ap.add_argument("--compare", metavar="DIR", default=None, help="also run the rigreplay rows from this tree")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as tmp:
        rows = {k: v for k, v in commands(Path(tmp) / "out.parquet").items() if not args.only or k in args.only}
        print(f"{'command':32s} {'best s':>8s} {'median s':>9s} {'CPU s':>7s}  target")
        for name, cmd in rows.items():
            runs = variants(name, cmd, args.compare)
            for c, env in runs.values():
                run_once(c, env)  # warm-up: numba's cache, the page cache
            times = {k: [] for k in runs}
            for _ in range(args.repeat):  # alternating, so that the variants share the machine's load
                for k, (c, env) in runs.items():
                    times[k].append(run_once(c, env))
            for k, t in times.items():
                best, target = min(t), TARGETS_S.get(k)
                verdict = "" if target is None else f"<= {target:g} s: {'meets' if best[0] <= target else 'MISSES'}"
                print(f"{k:32s} {best[0]:8.2f} {statistics.median(r[0] for r in t):9.2f} {best[1]:7.2f}  {verdict}",
                      flush=True)
    print(f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)")


if __name__ == "__main__":
    main()
