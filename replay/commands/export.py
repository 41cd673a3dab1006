"""``rigreplay export``: the analysis of one log as an .rrd file, headless."""
from __future__ import annotations

import argparse
from pathlib import Path

from . import _types as T
from ._log_args import add_log_arguments, analyze_args, print_summary, strict_code

HELP = "analyze a log and write it, with the model beside it, to an .rrd file (no viewer needed)"
DESCRIPTION = """\
Write the measured signals, the model's prediction, the growth rates, v* and a summary to an
.rrd file with a default layout; open it later with `rerun OUT.rrd` (rerun-sdk 0.41). Nothing
is displayed and no viewer process is started: this is the path for CI and batch jobs. The
file appears under its name only when complete.

examples:
  rigreplay export sample_logs/tire2_v10.blf -o out/tire2.rrd
  rigreplay export my_rig.mcap --tire my_tire.toml --rig my_rig.toml -o out/my_rig.rrd --timings
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``export``: the log's arguments, the .rrd to write, ``--timings`` and ``--signals``."""
    add_log_arguments(p)
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT.rrd", help=".rrd file to write")
    p.add_argument("--timings", action="store_true", help="print the time spent decoding, analyzing and in Rerun")
    p.add_argument("--signals", action="append", metavar="PATTERN", help=T.SIGNALS_HELP)


def viewer_command() -> str:
    """How to start the viewer that matches this SDK, as short as it can be written here."""
    import os
    import shutil

    from ..rerun_out.sinks import viewer_executable

    exe = viewer_executable()
    if exe is None:
        return "rerun"
    if shutil.which("rerun") == exe:
        return "rerun"
    rel = os.path.relpath(exe)
    return rel if not rel.startswith("..") else exe


def run(args: argparse.Namespace) -> int:
    """``export``: writes the analysis to the .rrd and prints its summary; exit status 0, 4 with
    ``--strict`` when anything warned; ``OutputError`` for an output that is not .rrd."""
    from ..errors import OutputError

    if args.output.suffix.lower() != ".rrd":
        raise OutputError(str(args.output), "the output must be an .rrd file")
    from ..rerun_out.rrd_file import write_rrd

    analysis, timing = analyze_args(args)
    timing["rerun_s"] = write_rrd(analysis, args.output, log_signals=T.signal_patterns(args.signals))
    print_summary(analysis)
    print(f"wrote {args.output} (open it with: {viewer_command()} {args.output})")
    if strict_code(args, analysis):
        return 4
    if args.timings:
        print("timings: " + ", ".join(f"{k.removesuffix('_s')} {v:.3f} s" for k, v in timing.items()))
    return 0
