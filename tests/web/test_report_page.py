"""The batch's report.html in a real browser (chromium, puppeteer-core; as test_web_viewer.py):
the truncated sample log's banner is on the page above the table, the table sorts by a click on
a header (numbers as numbers, a missing value last, a second click the other way) and the filter
box keeps only the rows holding its text."""
from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from rigreplay.replay.batch import run_batch

from ..conftest import SAMPLES
from .test_web_viewer import HERE, NODE_HOME, _chromium, _puppeteer

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)


def test_the_report_page_warns_sorts_and_filters(tmp_path):
    chromium = _chromium()
    _puppeteer()
    shutil.copy(HERE / "report_page.mjs", NODE_HOME / "report_page.mjs")
    logs = [SAMPLES / n for n in ("tire2_truncated.blf", "tire2_v10.blf", "tire_stiff_v10.blf", "tire1_v10.asc")]
    res = run_batch([str(p) for p in logs], tmp_path / "out", progress=False)
    png = tmp_path / "report.png"
    r = subprocess.run(["node", str(NODE_HOME / "report_page.mjs"), chromium, res.outputs["html"].resolve().as_uri(),
                        str(png)], capture_output=True, text=True, timeout=120, cwd=NODE_HOME)
    assert r.returncode == 0, r.stderr[-2000:]
    page = json.loads(r.stdout.strip().splitlines()[-1])
    (banner,) = page["banners"]
    assert banner["shown"] and banner["text"].startswith("tire2_truncated.blf") and "truncated" in banner["text"]
    assert sorted(page["before"]) == sorted(p.name for p in logs)
    numbers = [float(v) for v in page["up"] if v]
    assert numbers == sorted(numbers) and page["up"][-1] == ""  # tire1: no v* measured, last
    assert [float(v) for v in page["down"] if v] == sorted(numbers, reverse=True)
    assert page["filtered"] == ["tire_stiff_v10.blf"]
    assert png.stat().st_size > 10_000
