"""`rigreplay report` of one log against `rigreplay analyze` of it (issue #38: a one-log report
within 2x its analyze), in this process, both warm (a first run of each before the timed ones):
the analysis alone (open, analyze: what `analyze` does besides printing) and the whole report
(the same analysis, every figure drawn and the page written). Prints both, the ratio and where
the report's time goes (analysis, the event's figures, the figures across the logs, writing).
Usage: python bench/bench_report.py [LOG]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SAMPLES = HERE.parent / "sample_logs"
TARGET = 2.0


def main() -> None:
    from rigreplay.replay.batch import BatchOptions
    from rigreplay.replay.commands.report import build
    from rigreplay.replay.logs import LogOptions, analyze_log
    from rigreplay.replay.report.html import write_report

    ap = argparse.ArgumentParser()
    ap.add_argument("log", nargs="?", default=str(SAMPLES / "tire2_v10.blf"))
    log = Path(ap.parse_args().log)

    def analyze():
        return analyze_log(log, LogOptions())

    parts: dict[str, float] = {}

    def report(out: Path):
        last = [None, time.perf_counter()]

        def step(name):
            now = time.perf_counter()
            if last[0] is not None:
                kind = last[0].split(" ")[0]
                parts[kind] = parts.get(kind, 0.0) + now - last[1]
            last[:] = [name, now]

        page, images = build([log], BatchOptions(), step=step)
        step("writing")
        write_report(out, page, images)
        step("end")

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "r.html"
        analyze(), report(out)  # warm: imports, kernels, fonts
        a = min(_timed(analyze) for _ in range(3))
        parts.clear()
        r = min(_timed(lambda: report(out)) for _ in range(3))
    print(f"{log.name}: analyze {a:.2f} s, report {r:.2f} s: {r / a:.2f}x "
          f"({'meets' if r / a <= TARGET else 'MISSES'} the {TARGET:g}x target)")
    print("  report's time, summed over the 3 runs: "
          + ", ".join(f"{k} {v:.2f} s" for k, v in sorted(parts.items(), key=lambda kv: -kv[1])))


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
