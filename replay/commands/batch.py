"""``rigreplay batch``: many logs, one summary table, report and comparison .rrd."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import _types as T

HELP = "analyze many logs in parallel (local processes or a Dask cluster): summary table, report, comparison .rrd"
DESCRIPTION = """\
Analyze every log given (files, folders searched recursively, globs) and write to OUT_DIR:
  summary.parquet, summary.csv  one row per braking event: file, tire, test id, F_z, v0 (drum
                                speed at brake apply), v at lock,
                                v* measured with its interval or bound, v* model, their
                                difference, peak growth rates, mode frequency, the status
                                (measured, above, below, not_observable, stable_above_floor;
                                error, no event), the error of a log
                                that could not be read (a bad log never stops the batch), and
                                the warnings reading it gave (truncated, unknown ids, ...)
  report.md                     per tire: events per status, v* measured vs model
  report.html                   the summary table, Figure 4 with the measured v* and the
                                Figure 5 plane per tire, images embedded (per-event pictures:
                                rigreplay report)
  comparison.rrd                every test overlaid, coloured by tire, aligned at the hub at
                                rest (ring speed and sigma over time, sigma over drum speed);
                                v* per test; measured v* against K_T over the model's v*(K_T)
                                curve (the paper's Figure 4 with the data on it)
  rrd/                          one .rrd per log, with --per-log-rrd
Exit status: 0; 2 when any log could not be read (its row says why) or the inputs hold no log
(an empty folder, a glob matching nothing: nothing is written); 3 with --fail-on unstable /
mismatch when an event is, or when an event fails --spec; 1 for an error of the command itself (OUT_DIR one of the inputs).
Results are cached in OUT_DIR/cache by content hash (log, its manifest, parameter files,
options): a re-run only analyzes what changed, unless --force.

examples:
  rigreplay batch sample_logs -o out/batch
  rigreplay batch 'rig_logs/**/*.blf' -o out/batch --workers 2 --per-log-rrd
  rigreplay batch rig_logs -o out/batch --scheduler tcp://scheduler:8786
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``batch``: the inputs, the output folder, the workers or cluster, the files for logs that name
    none, the outputs wanted, ``--spec`` and ``--fail-on``."""
    p.add_argument("inputs", nargs="+", metavar="PATH_OR_GLOB", help="log files, folders (recursive) or globs")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT_DIR")
    p.add_argument("--workers", type=T.whole_positive, default=None, metavar="N",
                   help="local worker processes (default: cores, max 8)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask distributed cluster instead")
    p.add_argument("--per-log-rrd", action="store_true", help="also write one .rrd per log into OUT_DIR/rrd/")
    p.add_argument("--force", action="store_true", help="re-analyze every log, ignoring cached results")
    p.add_argument("--tables-only", action="store_true",
                   help="write summary.parquet, summary.csv and report.md only, no report.html and comparison.rrd "
                        "(drawing their figures is most of a re-run's time; e.g. a CI job that reads the table)")
    p.add_argument("--tire", type=Path, help="tire file for logs whose metadata names none")
    p.add_argument("--rig", type=Path, help="rig file for logs whose metadata names none")
    p.add_argument("--dbc", type=Path, help="DBC for CAN logs whose manifest names none")
    p.add_argument("--channels", type=Path, help="channel mapping for every log")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print each log's result (as analyze --json) and the summary "
                                                      "table's rows as JSON (docs/results.md)")
    p.add_argument("--spec", type=Path, metavar="SPEC.toml",
                   help="a lab's pass/fail criteria per tire (v_star_max_mps, v_star_min_mps, statuses, model_agrees; "
                        "README, replay/spec.py): judged on the 95 %% interval; a spec column, a verdict line, "
                        "exit 3 when an event fails (an event the data cannot tell is said, not failed)")
    p.add_argument("--fail-on", action="append", default=[], choices=("error", "unstable", "mismatch"),
                   help="exit 3 when any event is unstable (v* measured or above the test) or when measured and "
                        "model v* disagree beyond their intervals (mismatch); 'error' is always on: exit 2 when "
                        "any log cannot be read")


def run(args: argparse.Namespace) -> int:
    """``batch``: analyzes every log into the summary table and report in the output folder; exit
    status 0, 2 when no log was found or one could not be read, 3 when the spec or ``--fail-on`` fails."""
    from ..analysis.result import LogResult
    from ..batch import BatchOptions, NoLogsError, default_workers, run_batch
    from ..batch_table import FAIL_ON
    from ..spec import load_spec

    spec = load_spec(args.spec) if args.spec else None  # a mistake in it said before any work
    opt = BatchOptions(tire=str(args.tire) if args.tire else None, rig=str(args.rig) if args.rig else None,
                       dbc=str(args.dbc) if args.dbc else None, channels=str(args.channels) if args.channels else None,
                       rrd_dir=str(args.output / "rrd") if args.per_log_rrd else None)
    try:
        res = run_batch(args.inputs, args.output, opt=opt, workers=args.workers or default_workers(),
                        scheduler=args.scheduler, force=args.force, progress=not args.no_progress,
                        tables_only=args.tables_only, spec=spec)
    except NoLogsError as exc:  # nothing to analyze: an error of the inputs (exit 2), nothing written
        print(f"error: {exc}", file=sys.stderr)
        return 2
    n_files = len({r.file for r in res.rows})
    bad = sum(FAIL_ON["error"](r) for r in res.rows)
    if args.json:

        from ..analysis.result import to_json
        from ..schema import SCHEMA_VERSION
        from ..serialise import dumps, plain

        # each log as analyze --json prints it, and the table's rows (replay/result.schema.json: BatchOutput)
        logs = [to_json(x) if isinstance(x, LogResult) else plain(x) for x in res.logs]
        print(dumps({"schema_version": SCHEMA_VERSION, "logs": logs, "rows": res.rows}))
    else:
        print(f"{n_files} logs ({res.analyzed} analyzed, {res.skipped} up to date), {len(res.rows)} rows, "
              f"{bad} unreadable")
        for path in res.outputs.values():
            print(f"wrote {path}")
        print((res.outputs["report"]).read_text())
    if spec is not None and _spec_failed(spec, res.rows):
        return 3
    if bad:
        return 2
    failed = {name: sum(FAIL_ON[name](r) for r in res.rows) for name in args.fail_on if name != "error"}
    if any(failed.values()):
        print("failing (--fail-on): " + ", ".join(f"{n} {name}" for name, n in failed.items() if n), file=sys.stderr)
        return 3
    return 0


def _spec_failed(spec, rows: list) -> bool:
    """The spec's verdict per event on stderr (the failing and undecided ones named) and whether any failed."""
    from ..spec import FAIL, PASS, UNKNOWN, judge

    verdicts = [(r, *judge(spec, r)) for r in rows]
    count = {v: sum(1 for _, x, _ in verdicts if x == v) for v in (PASS, FAIL, UNKNOWN)}
    print(f"spec {spec.source}: {count[PASS]} pass, {count[FAIL]} fail, {count[UNKNOWN]} cannot be told "
          f"({len(rows) - sum(count.values())} not judged)", file=sys.stderr)
    for r, v, why in verdicts:
        if v in (FAIL, UNKNOWN):
            print(f"  {v}: {r.file} event {r.event} ({r.tire}): {why}", file=sys.stderr)
    return count[FAIL] > 0
