"""The screenshots a reviewer looks at (issue #38): the native viewer (``native.screenshot``, under
Xvfb) on the sample log, the truncated one, the two-event one, a log of a new rig (a rigid rig made
with ``rigreplay new rig`` and simulated on it) and a batch's comparison.rrd, at the viewer's
default window (800 x 500 points, drawn at 2x), 1600 x 1000 and 1920 x 1080 points; and the batch's
report.html in chromium. ``docs/screenshots/`` keeps the 800 x 500 ones (the smallest: where
cut titles and crowded labels show first).

Usage: python -m tests.web.shoot OUT_DIR [--sizes 800x500,1600x1000,1920x1080]
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from rigreplay.replay.cli import main as rigreplay

from ..conftest import SAMPLES
from .native import screenshot

SIZES = ("800x500", "1600x1000", "1920x1080")


def recordings(work: Path) -> dict[str, Path]:
    """name -> .rrd: the sample logs, a new rigid rig's simulated log, a batch's comparison."""
    out = {}
    for name, log in (("sample", "tire2_v10.blf"), ("truncated", "tire2_truncated.blf"),
                      ("two_events", "tire2_two_events.blf")):
        out[name] = work / f"{name}.rrd"
        assert rigreplay(["export", str(SAMPLES / log), "-o", str(out[name])]) == 0
    rig = work / "new_rig.toml"
    rig.unlink(missing_ok=True)
    assert rigreplay(["new", "rig", str(rig)]) == 0
    rig.write_text(rig.read_text().replace('suspension = "compliant"', 'suspension = "rigid"')
                   .replace('name = "my_rig"', 'name = "rigid_rig"'))
    assert rigreplay(["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(rig),
                      "-o", str(work / "new_rig.blf"), "--v0-mps", "8"]) == 0
    out["new_rig"] = work / "new_rig.rrd"
    assert rigreplay(["export", str(work / "new_rig.blf"), "--tire", str(SAMPLES / "tires/tire2.toml"),
                      "--rig", str(rig), "-o", str(out["new_rig"])]) == 0
    shutil.rmtree(work / "batch", ignore_errors=True)
    assert rigreplay(["batch", str(SAMPLES), "-o", str(work / "batch"), "--no-progress"]) in (0, 2)
    out["comparison"] = work / "batch" / "comparison.rrd"
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--sizes", default=",".join(SIZES))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for name, rrd in recordings(args.out).items():
        for size in args.sizes.split(","):
            w, h = (int(x) for x in size.split("x"))
            png = args.out / f"{name}_{size}.png"
            screenshot(rrd, png, screen=f"{2 * w}x{2 * h}", window=size)
            print(png, flush=True)
    page = args.out / "batch" / "report.html"
    node = Path.home() / ".cache" / "rigreplay-webtest"
    if shutil.which("chromium") and (node / "node_modules").exists():
        shutil.copy(Path(__file__).with_name("report_page.mjs"), node / "report_page.mjs")
        subprocess.run(["node", str(node / "report_page.mjs"), shutil.which("chromium"), page.resolve().as_uri(),
                        str(args.out / "report_html.png")], cwd=node, check=True, capture_output=True)
        print(args.out / "report_html.png")
    else:
        print("no chromium / puppeteer-core: the report page not shot (make test runs tests/web once)", file=sys.stderr)


if __name__ == "__main__":
    main()
