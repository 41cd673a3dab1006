"""Arguments and steps shared by the commands that analyze one log (analyze, export, view)."""
from __future__ import annotations

import argparse
from pathlib import Path

from . import _types as T


def add_log_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of a command that analyzes one log: the log, ``--tire``, ``--rig``, ``--dbc``,
    ``--channels`` and ``--strict``."""
    p.add_argument("log", type=T.log_path, metavar="LOG",
                   help="rig log: CAN (.blf .asc .log .trc .csv .mf4 .db, .gz) or .mcap; a path or a URL fsspec reads "
                        "(file://, s3://, https://, ...)")
    p.add_argument("--tire", type=Path, metavar="TIRE.toml",
                   help="tire parameters (default: the tire_file in the log's manifest / MCAP metadata)")
    p.add_argument("--rig", type=Path, metavar="RIG.toml",
                   help="rig parameters (default: the rig_file in the log's manifest / MCAP metadata)")
    p.add_argument("--dbc", type=Path, metavar="DBC", help="CAN database (default: from the manifest or beside the log)")
    p.add_argument("--channels", type=Path, metavar="MAP.toml",
                   help="channel mapping, roles -> signals/topics (default: the sample rig's; docs/channels.md)")
    p.add_argument("--strict", action="store_true",
                   help="exit with code 4 when reading or the consistency checks warned (for CI)")


def analyze_args(args):
    """Decode, resolve parameters, analyze (replay/logs.py: the flags name this log's files):
    returns (analysis, seconds per stage). What reading noticed is printed on stderr
    (``warning: ...``) and kept in ``analysis.warnings``, so that ``--json`` carries it."""
    import sys
    import time

    from ..logs import LogOptions, analyze_log, check_named_inputs, open_log

    opt = LogOptions(tire=args.tire, rig=args.rig, dbc=args.dbc, channels=args.channels, flags_win=True)
    t0 = time.perf_counter()
    check_named_inputs(Path(str(args.log)), opt)  # every missing file said at once
    rec = open_log(args.log, opt).recording()
    t1 = time.perf_counter()
    analysis = analyze_log(rec, opt)
    t2 = time.perf_counter()
    for w in analysis.summary().warnings:
        print(f"warning: {w.message}" if w.code == "reading" else f"warning: [{w.code}] {w.message}", file=sys.stderr)
    return analysis, {"decode_s": t1 - t0, "model_and_estimation_s": t2 - t1}


STRICT_EXIT = 4  # --strict: reading or a consistency check warned


def strict_code(args, analysis) -> int:
    """The exit code --strict asks for: 4 when anything warned, else 0."""
    return STRICT_EXIT if getattr(args, "strict", False) and analysis.summary().warnings else 0


def print_summary(analysis) -> None:
    """The analysis in a few lines on stdout: the log, then each event's lock, load and v* (measured
    and model), then the notes."""
    from ..analysis.result import measured_text, model_text

    s = analysis.summary()
    print(f"{s.file}: {s.tire} on {s.rig}, {s.duration_s:.2f} s, {len(s.events)} braking event(s)")
    for e in s.events:
        rest = f", hub at rest {1e3 * (e.t_rest_s - e.t_lock_s):.0f} ms later" if e.t_rest_s > e.t_lock_s else ""
        print(f"  event {e.event}: lock t = {e.t_lock_s:.3f} s at {e.v_lock_mps:.2f} m/s{rest}, "
              f"F_z {e.normal_load_n:.0f} N; v* measured {measured_text(e)}, model {model_text(e)}")
        print(f"    ({e.v_star_measured_status}, {e.v_star_measured_method}: {e.v_star_measured_note})")
    for n in s.notes:
        print(f"  note: {n}")
