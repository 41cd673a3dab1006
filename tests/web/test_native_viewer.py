"""The native viewer at 1600 x 1000 px (the README's command under Xvfb: 800 x 500 points at 2x,
a small laptop window), opening the two-event log (the layout of a one-event log is its first tab):
every view of the default layout draws something in its plot area (no legend over it, nothing left
blank)."""
from __future__ import annotations

import pytest

from rigreplay.replay.cli import main

from ..conftest import SAMPLES
from .native import content, screenshot, share_of, size

W, H = 1600, 1000
# the plot areas of the default layout's first tab, px (x0, y0, x1, y1), inside the axes
AREAS = {"ring speed": (70, 195, 940, 370), "residual": (80, 472, 940, 528), "growth rate": (80, 602, 940, 728),
         "sigma(v)": (1010, 210, 1580, 430), "spectrogram": (1010, 520, 1580, 700),
         "whole log: drum speed": (60, 835, 1580, 910)}

pytestmark = pytest.mark.slow  # (seconds each: the `slow` tier)


@pytest.mark.slow
@pytest.mark.parametrize("log", ["tire2_two_events.blf"])
def test_every_view_draws_in_a_small_window(log, tmp_path):
    rrd, png = tmp_path / "x.rrd", tmp_path / f"{log}.png"
    assert main(["export", str(SAMPLES / log), "-o", str(rrd)]) == 0
    screenshot(rrd, png)
    assert size(png) == (W, H)
    blank = {name: round(content(png, box), 4) for name, box in AREAS.items() if content(png, box) < 0.02}
    assert not blank, f"{png}: blank plot areas {blank}"
    # and each draws what it should: the measured ring speed (blue) over the model (red), the whole
    # log's drum speed (green), the spectrogram's colour scale (viridis' teal and yellow)
    for name, rgb in (("ring speed", (31, 119, 180)), ("ring speed", (240, 90, 90)),
                      ("whole log: drum speed", (44, 160, 44)), ("spectrogram", (33, 145, 140)),
                      ("sigma(v)", (214, 39, 40))):
        assert share_of(png, AREAS[name], rgb) > 0.002, f"{png}: no {rgb} in the {name} plot"
