"""The fit's .rrd: each ``fit.FitCurve`` as a measured and a fitted series, one view per quantity."""
from __future__ import annotations

from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from .rrd_file import rrd_file
from .send import scalars, style
from .sinks import APPLICATION_ID

VIEWS = {"drum_speed_mps": "Drum speed: measured vs fitted friction [m/s]",
         "ring_speed_radps": "Ring speed after lock: measured vs fitted model [rad/s]",
         "wheel_speed_radps": "Hub speed after lock: measured vs fitted model [rad/s]",
         "ring_twist_rad": "Sidewall twist after lock: measured vs fitted model [rad]"}


def write_fit_rrd(curves, path: Path) -> None:
    contents = {q: [f"{c.entity}/**" for c in curves if c.quantity == q] for q in VIEWS}
    bp = rrb.Blueprint(rrb.Vertical(*(rrb.TimeSeriesView(name=name, origin="/", contents=contents[q])
                                      for q, name in VIEWS.items() if contents[q])),
                       rrb.TimePanel(state="collapsed"))
    with rrd_file(path, rr.RecordingStream(APPLICATION_ID, recording_id="rigreplay-fit"), blueprint=bp) as stream:
        for c in curves:
            for name, vals, color in (("measured", c.measured, (31, 119, 180)), ("fitted", c.fitted, (214, 39, 40))):
                style(stream, f"{c.entity}/{name}", f"{c.label} {name}", color)
                scalars(stream, c.recording, f"{c.entity}/{name}", c.t_s, vals)
