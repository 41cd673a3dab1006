"""``rigreplay report``: one self-contained HTML file of the pictures people look at."""
from __future__ import annotations

import argparse
from pathlib import Path

HELP = "write a self-contained HTML report (figures embedded) of one or more logs"
DESCRIPTION = """\
Analyze the logs (files, folders, globs — as batch) and write one HTML file with every image
embedded: per braking event, the ring speed measured against the model alongside, the growth
rate over time and against drum speed with both v*; across the logs, the summary table, v*
against K_T over each tire's model curve (the paper's Figure 4) and the model's v* over
K_T x K_ST with the events marked (Figure 5, per tire on a compliant rig). A log that cannot
be read is a row of the table with its error. Figures are drawn with matplotlib headless, at
fixed sizes (800 x 320 and 800 x 480 px) and fonts.

examples:
  rigreplay report sample_logs/tire2_v10.blf -o out/tire2_v10.html
  rigreplay report sample_logs -o out/report.html --png out/figures
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``report``: the inputs, the HTML file to write, ``--png`` or ``--svg``, the files for logs that
    name none, and ``--no-progress``."""
    p.add_argument("inputs", nargs="+", metavar="LOG|DIR", help="log files, folders (recursive) or globs")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT.html")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--png", type=Path, metavar="DIR", help="also write every figure as a PNG file into DIR")
    out.add_argument("--svg", type=Path, metavar="DIR", help="also write every figure as an SVG file into DIR")
    p.add_argument("--tire", type=Path, help="tire file for logs whose metadata names none")
    p.add_argument("--rig", type=Path, help="rig file for logs whose metadata names none")
    p.add_argument("--dbc", type=Path, help="DBC for CAN logs whose manifest names none")
    p.add_argument("--channels", type=Path, help="channel mapping for every log")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def build(paths, opt, *, svg: bool = False, step=lambda name: None):
    """(the HTML page, its images) for ``paths`` analyzed with ``opt`` (a ``batch.BatchOptions``);
    ``step(name)`` is told as each part starts (the progress line)."""
    import threading

    from ..batch import analyze_for_batch
    from ..batch_figures import kt_curves, kt_kst_planes
    from ..batch_table import summary_frame

    # matplotlib's import (a fifth of a one-log report's own time) beside the first log's analysis
    threading.Thread(target=lambda: __import__("rigreplay.replay.report.html"), daemon=True).start()
    rows, logs, images = [], [], []
    for p in paths:
        step(f"analyzing {p.name}")
        analysis, job = analyze_for_batch(str(p), opt)
        from ..report.html import batch_images, document, event_images  # (imported meanwhile)

        rows.extend(job.rows)
        if analysis is not None:
            step(f"drawing {p.name}")
            ev = event_images(analysis, svg=svg)
            logs.append((analysis, ev))
            images.extend(im for ims in ev.values() for im in ims)
        else:
            step(f"{p.name}: not read")
    step("the figures across the logs")
    frame = summary_frame(rows)
    across = batch_images(frame, kt_curves(frame), kt_kst_planes(frame), svg=svg)
    title = f"rigreplay report: {paths[0].name}" if len(paths) == 1 else f"rigreplay report: {len(paths)} logs"
    return document(title=title, frame=frame, logs=logs, batch_figures=across), across + images


def run(args: argparse.Namespace) -> int:
    """``report``: analyzes the logs and writes the HTML report (and the figures' files); exit status
    0, ``OutputError`` for an output that is not .html."""
    from tqdm import tqdm

    from ..batch import BatchOptions, expand
    from ..errors import OutputError
    from ..report.html import write_report

    if args.output.suffix.lower() not in (".html", ".htm"):
        raise OutputError(str(args.output), "the report is an HTML file: name it .html")
    paths = expand([str(x) for x in args.inputs])
    opt = BatchOptions(tire=str(args.tire) if args.tire else None, rig=str(args.rig) if args.rig else None,
                       dbc=str(args.dbc) if args.dbc else None, channels=str(args.channels) if args.channels else None)
    # a step per log's analysis and drawing, the figures across them and the writing: the bar moves
    # from the first second, naming what it is at
    with tqdm(total=2 * len(paths) + 2, unit="step", desc="report", disable=args.no_progress) as bar:
        begun = []

        def step(name: str) -> None:  # the previous step is done (none before the first)
            bar.update(1 if begun else 0)
            begun.append(name)
            bar.set_postfix_str(name)

        page, images = build(paths, opt, svg=args.svg is not None, step=step)
        step("writing")
        write_report(args.output, page, images, png_dir=args.png, svg_dir=args.svg)
        bar.update(bar.total - bar.n)
    where = args.png or args.svg
    print(f"wrote {args.output} ({len(images)} figures{f'; files in {where}' if where else ''})")
    return 0
