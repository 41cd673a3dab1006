"""Every signal the log holds, in the .rrd beside the mapped roles (issue #38, item 3): what asammdf,
PlotJuggler or Foxglove plot without a channel map - a counter, a test id, a temperature - under
``/log/<message or topic>/<signal or field>``, each series named ``Message.Signal [unit]`` (the DBC's
unit; an MCAP field's name carries its own). The values are the inventory's (decoders/inventory.py,
the log streamed through once): at full rate up to ``TRACE_SAMPLES`` samples a signal, beyond that
the mean of each of that many buckets - memory stays bounded on long logs. ``only``: shell patterns
on ``Message.Signal`` / ``topic.field`` (``--signals``); ``()``: none."""
from __future__ import annotations

from fnmatch import fnmatchcase

import rerun as rr

LOG = "/log"
EVERY = ("*",)


def entity(owner: str, name: str) -> str:
    """The entity path of signal ``name`` of message or topic ``owner``: ``/log/<owner>/<name>``, escaped."""
    parts = [p for p in owner.split("/") if p] + [name]
    return LOG + "".join("/" + rr.escape_entity_path_part(p) for p in parts)


def send_log_signals(stream, rec, *, only: tuple[str, ...] = EVERY) -> int:
    """The log's signals onto ``stream`` on the recording's timeline; returns how many were sent."""
    if not only:
        return 0
    from ...decoders.notes import collecting
    from ..logs import LogOptions, open_log
    from .send import scalars

    dbc = next((p for p in rec.inputs if p.lower().endswith(".dbc")), None)
    with collecting():  # what reading the log says was said when the recording was read (Recording.notes)
        inv = open_log(rec.path, LogOptions(dbc=dbc)).inventory()
    shift = inv.start_epoch_s - rec.start_epoch_s  # the inventory's t = 0 on the recording's timeline
    sent = 0
    for s in inv.signals():
        label = f"{s.owner.strip('/')}.{s.name}"
        if s.trace is None or not s.trace.t_s.size or not any(fnmatchcase(label, p) for p in only):
            continue
        unit = s.dbc.unit if s.dbc is not None and s.dbc.unit else ""
        path = entity(s.owner, s.name)
        rr.log(path, rr.SeriesLines(names=f"{label} [{unit}]" if unit else label, widths=1.0), static=True,
               recording=stream)
        scalars(stream, rec, path, s.trace.t_s + shift, s.trace.mean)
        sent += 1
    return sent
