"""A batch's outputs from its table rows: summary.parquet / .csv, report.md, report.html and
comparison.rrd, each written atomically; the drawn ones skipped when the table is what they
were last drawn from, or left out on request (``tables_only``)."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from .analysis.oscillation import STATUSES
from .analysis.result import STATUS_WORDS
from .atomic import atomic_path
from .batch_table import summary_frame
from .safe_text import for_markdown, for_spreadsheet


def report_markdown(frame) -> str:
    """The batch's Markdown report: counts per status and v* (measured, model, difference) per tire."""
    import polars as pl
    from .analysis.result import UNREADABLE
    from .batch_table import rows_of
    from .report.html import summary_value  # v* to 0.01 m/s, n and the 95 % intervals' span
    from .spec import FAIL, PASS, UNKNOWN

    lines = ["# rigreplay batch report", ""]
    ok = frame.filter(pl.col("status").is_in(STATUSES))
    lines += [f"{frame['file'].n_unique()} logs, {ok.height} braking events, "
              f"{frame.filter(pl.col('status').is_in([str(s) for s in UNREADABLE])).height} unreadable logs.", ""]
    judged = frame.filter(pl.col("spec").is_not_null())
    if judged.height:  # batch --spec: the verdict first (spec.py)
        n = {v: judged.filter(pl.col("spec") == v).height for v in (PASS, FAIL, UNKNOWN)}
        lines += [f"**Spec: {'FAIL' if n[FAIL] else 'pass'}** — {n[PASS]} events pass, {n[FAIL]} fail, "
                  f"{n[UNKNOWN]} cannot be told from the data.", ""]
        lines += [f"- {v}: {for_markdown(r.file)} event {r.event}: {for_markdown(r.spec_reason)}"
                  for v in (FAIL, UNKNOWN) for r in rows_of(judged.filter(pl.col("spec") == v))]
        lines.append("")
    if ok.height:  # narrow enough for a terminal: v* per tire, then the statuses in words
        cols = ["tire", "events", "v* measured [m/s]", "v* model [m/s]", "measured − model [m/s]"]
        lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        tires = sorted(ok["tire"].unique().to_list())
        for tire in tires:
            t = ok.filter(pl.col("tire") == tire)
            lines.append(f"| {for_markdown(tire)} | {t.height} | "
                         + " | ".join(summary_value(t, k) for k in ("measured", "model", "difference")) + " |")
        lines += ["", "Each cell: the mean over the tire's events (the span of their 95 % intervals, n events).", "",
                  "Statuses: v* measured, or what the data show instead (docs/estimation.md):", ""]
        for tire in tires:
            t = ok.filter(pl.col("tire") == tire)
            counts = [(STATUS_WORDS.get(st, st), t.filter(pl.col("status") == st).height) for st in STATUSES]
            lines.append(f"- {for_markdown(tire)}: " + ", ".join(f"{n} {w}" for w, n in counts if n))
        lines.append("")
    bad = frame.filter(~pl.col("status").is_in(STATUSES))
    if bad.height:
        lines += ["## Logs without a result", ""]
        lines += [f"- {for_markdown(r.file)}: {r.status}" + "".join(f": {for_markdown(x)}" for x in (r.error, r.warnings) if x)
                  for r in rows_of(bad)]
    return "\n".join(lines) + "\n"


DRAWN = ("rrd", "html")  # the outputs drawn from the table (figures): ``tables_only`` leaves them out


def write_outputs(rows: list, out_dir: Path, *, progress: bool = False, tables_only: bool = False,
                  traces=()) -> dict[str, Path]:
    """Write a batch's outputs into ``out_dir`` from its table rows: ``summary.parquet``,
    ``summary.csv``, ``report.md``, ``report.html`` and ``comparison.rrd``, each atomically; outputs
    whose inputs did not change since the last run are kept. ``tables_only``: the tables and
    report.md alone (drawing the others is most of a cached re-run's time); drawn outputs of an
    earlier run are kept when they show this table, else removed (they would contradict it).
    ``rows``: ``batch_table.Row``; ``traces``: each event's ``batch_traces.EventTrace``, the comparison's overlays.
    Returns the paths by kind, of the outputs the folder now holds."""
    from tqdm import tqdm  # (the outputs' own progress line: drawing them takes a while)

    frame = summary_frame(rows)
    outs = {"parquet": out_dir / "summary.parquet", "csv": out_dir / "summary.csv", "report": out_dir / "report.md",
            "rrd": out_dir / "comparison.rrd", "html": out_dir / "report.html"}
    csv = for_spreadsheet(frame).write_csv()  # (cells a spreadsheet would run as formulas neutralised)
    # the figures, the comparison .rrd and the HTML page depend on the table alone: a re-run
    # whose table is what the last run drew (every log a cache hit) does not draw them again
    from .batch_traces import to_plain

    digest = hashlib.sha256((_outputs_version() + csv + json.dumps([to_plain(t) for t in traces])).encode()).hexdigest()
    stamp = out_dir / ".outputs.sha256"
    current = stamp.is_file() and stamp.read_text() == digest
    if all(p.is_file() for p in outs.values()) and current:
        return outs
    if tables_only:
        _write_tables(frame, csv, outs)
        if not (current and all(outs[k].is_file() for k in DRAWN)):
            for k in DRAWN:
                outs[k].unlink(missing_ok=True)
            stamp.unlink(missing_ok=True)
        return {k: p for k, p in outs.items() if p.is_file()}
    with tqdm(total=5, unit="output", desc="writing outputs", disable=not progress) as bar:
        report = _write_tables(frame, csv, outs)
        _draw_outputs(frame, outs, report, traces, lambda name: (bar.set_postfix_str(name, refresh=False), bar.update(1)))
    with atomic_path(stamp) as tmp:
        tmp.write_text(digest)
    return outs


def _write_tables(frame, csv: str, outs: dict[str, Path]) -> str:
    """summary.parquet, summary.csv and report.md; returns the report's text."""
    with atomic_path(outs["parquet"]) as tmp:
        frame.write_parquet(tmp)
    with atomic_path(outs["csv"]) as tmp:
        tmp.write_text(csv)
    report = report_markdown(frame)
    with atomic_path(outs["report"]) as tmp:
        tmp.write_text(report)
    return report


def _outputs_version() -> str:
    """What else the drawn outputs depend on: the installed rigreplay and rerun-sdk."""
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for dist in ("rigreplay", "rerun-sdk", "matplotlib"):
        try:
            out.append(f"{dist}={version(dist)}")
        except PackageNotFoundError:
            out.append(f"{dist}=?")
    return ";".join(out) + "\n"


def _draw_outputs(frame, outs: dict[str, Path], report: str, traces, step) -> None:
    """``step(name)``: the previous output is done, ``name`` is next (the progress line)."""
    from .batch_figures import kt_curves, kt_kst_planes
    from .report.html import batch_images, document, write_report
    from .rerun_out.comparison import write_comparison

    step("the model's v*(K_T) and K_T x K_ST planes")
    curves, planes = kt_curves(frame), kt_kst_planes(frame)
    step("the figures")  # Figure 4 and the planes (per-event pictures are `rigreplay report`'s: batches are large)
    images = batch_images(frame, curves, planes)  # drawn once, for the .rrd and the page
    step("comparison.rrd")
    write_comparison(frame, curves, outs["rrd"], report=report, images=images, traces=list(traces))
    step("report.html")
    write_report(outs["html"], document(title=f"rigreplay batch report: {frame['file'].n_unique()} logs", frame=frame,
                                        batch_figures=images), images)
    step("done")
