"""A live session (``replay.live``) to Rerun: the same entities as ``export``, sent as they come —
each role's new samples every tick, an event's lock in the text log, the model alongside so far
(``/event_i/ring_speed_radps/model_live``), when the drum stops the event's full result
(``send_event``, with its last causal sigma as ``/event_i/sigma_per_s/live``) and the summary —
and the open event's views under fixed paths (``/live/...``: the causal sigma, the sigma(v) picture
and v* so far, the model so far; after the stop the event's final sigma and picture), shown by one
fixed "live" tab. rerun-sdk 0.41 keeps every blueprint it builds in memory (about 0.45 MB + 0.3 MB
a tab, freed by nothing): the live layout is sent once, at the start, and the export's (a tab per
kept event) once, at the end. Nothing is computed here."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import rerun as rr

from ..analysis.analyze import Analysis
from ..analysis.picture import sigma_of_speed
from .blueprint import EventSpan, Layout, build_blueprint, event_spans, signal_ranges
from .layout import EVENTS, MODEL_UNDER, RING, SIGMA, SIGMA_OF_SPEED, SIGNAL_VIEWS, SIGNALS, SUMMARY, TIMELINE, \
    WALL_TIMELINE, event_root
from .plot2d import send_sigma_of_speed
from .send import (ABSOLUTE_AFTER_S, _with_gap_breaks, scalars, send_event, send_growth, send_properties, send_signal_styles,
                   send_text_log, style, summary_markdown)

LIVE = "/live"  # the open (or the last) event's views, under paths that do not change
LIVE_SPAN_S = 12.0  # the live tab's time plots: the last this long before the time cursor (the newest data)
OPEN_SPAN_S = 10.0  # an event still open at the end: its tab shows this long after its lock
SUMMARY_EVERY_S = 1.0  # the summary (every kept event's text) is rewritten for the live estimates this often


class LiveSender:
    """Sends a session's ``Tick`` s to ``stream``; ``analysis()`` gives the finished events so far.
    The new samples go out in the caller's thread (the latency of what the bus said); an event's
    results, which take longer to send, go out in a thread of their own (``close`` waits for it)."""

    def __init__(self, stream, tire, rig, *, analysis, signals_every_s: float = 0.0):
        import queue
        import threading

        self.stream, self.tire, self.rig, self.analysis = stream, tire, rig, analysis
        # an .rrd indexes every chunk in memory until it is closed: a file gets its samples in
        # larger pieces (a viewer, every tick)
        self.signals_every_s, self.next_signals = signals_every_s, 0.0
        self.lane: queue.Queue = queue.Queue()
        self.failed: BaseException | None = None
        self.thread = threading.Thread(target=self._lane, name="rigreplay-live-send", daemon=True)
        self.thread.start()
        self.sent: dict[str, float] = {}  # role -> the last sample time sent
        self.started = False
        self.last = None  # the latest Recording (a tick without new samples has none)
        self.styled: set[str] = set()  # the /live series styled so far
        self.opened: dict[int, object] = {}  # index -> BrakingEvent (open)
        self.ranges: dict[str, tuple[float, float]] = {}
        self.live_lines: dict[int, str] = {}
        self.last_causal: dict[int, object] = {}  # index -> its latest causal estimate (open events)
        self.next_summary = 0.0

    def tick(self, t) -> None:
        """Sends one ``Tick``: first the properties, styles and live layout; each role's new samples (at
        most every ``signals_every_s``); its events and results to the sending thread, whose error it raises."""
        if self.failed is not None:
            raise self.failed
        rec = t.recording = t.recording or self.last
        if rec is None:
            return
        self.last = rec
        if not self.started:
            send_properties(self.stream, Analysis(rec, self.tire, self.rig, []))
            send_signal_styles(self.stream, rec)
            rr.send_blueprint(live_blueprint(), make_active=True, make_default=True, recording=self.stream)
            self.started = True
        now = time.monotonic()
        if now >= self.next_signals or t.finished:
            self.next_signals = now + self.signals_every_s
            if getattr(t, "samples", None) is None:
                self._signals({r: (tb["t_s"].to_numpy(), tb["value"].to_numpy()) for r, tb in rec.series.items()},
                              rec.gaps, rec.start_epoch_s)
            else:
                self._signals(t.samples.series, t.samples.gaps, rec.start_epoch_s)
        if t.opened or t.causal or t.models or t.finished:
            self.lane.put(t)

    def close(self) -> None:
        """Wait until everything handed to the sending thread is sent (and the summary with it)."""
        self.lane.put(None)
        self.thread.join()
        if self.failed is not None:
            raise self.failed

    def _lane(self) -> None:
        while (t := self.lane.get()) is not None:
            if self.failed is None:
                try:
                    self._results(t)
                except Exception as exc:  # said by the caller's next tick (or close)
                    self.failed = exc
        if self.failed is None and self.last is not None:
            self.blueprint(self.last)
            self.summary()

    def _results(self, t) -> None:
        rec = t.recording
        for ev in t.opened:
            self.opened[ev.index] = ev
            items = [(ev.t_brake_s, f"event {ev.index}: brake applied", "INFO")] if ev.t_brake_s is not None else []
            send_text_log(self.stream, rec, items + [(ev.t_lock_s, f"event {ev.index}: wheel locked at "
                                                                   f"{ev.v_lock_mps:.2f} m/s (live)", "INFO")])
        for c in t.causal:  # the open event's views (the fixed paths); its own, once, when it is finished
            send_growth(self.stream, rec, c.index, c.growth, first="live" not in self.styled, name="live", root=LIVE)
            self.styled.add("live")
            send_sigma_of_speed(self.stream, f"{LIVE}/{SIGMA_OF_SPEED}", c.picture)
            self.live_lines[c.index] = _live_line(c)
            self.last_causal[c.index] = c
        for m in t.models:
            for root in (event_root(m.index), LIVE):
                path = f"{root}/{RING}/model_live"
                style(self.stream, path, f"event {m.index}: ring speed model so far [rad/s]", MODEL_UNDER, width=4.0)
                scalars(self.stream, rec, path, m.run.t_s, m.run.ring_speed_radps)
        for f in t.finished:
            ea, i = f.analysis, f.analysis.event.index
            send_event(self.stream, f.recording, ea)
            if (c := self.last_causal.pop(i, None)) is not None:
                send_growth(self.stream, rec, i, c.growth, name="live")
            send_growth(self.stream, f.recording, i, ea.growth, first="measured" not in self.styled, root=LIVE)
            self.styled.add("measured")
            send_sigma_of_speed(self.stream, f"{LIVE}/{SIGMA_OF_SPEED}", sigma_of_speed(ea))
            self.opened.pop(i, None)
            self.live_lines.pop(i, None)
        now = time.monotonic()
        if t.finished or t.opened or (t.causal and now >= self.next_summary):  # the live lines a second at a time
            self.next_summary = now + SUMMARY_EVERY_S
            self.summary()

    def _signals(self, series, gaps, epoch_s: float) -> None:
        """Each role's samples newer than those sent (gaps broken as ``send_signals`` does): one
        columnar chunk per role, its arrow arrays made here (``fast_columns``)."""
        for role, (tt, v) in series.items():
            last = self.sent.get(role, -1e300)
            new = tt > last
            if not new.any():
                continue
            tt, v = tt[new], v[new]
            spans = [s for s in gaps.get(role, []) if s[0] >= last]
            fast_scalars(self.stream, f"/signals/{role}", *_with_gap_breaks(tt, v, spans), epoch_s=epoch_s)
            self.sent[role] = float(tt[-1])

    def blueprint(self, rec) -> None:
        """The export's layout over the kept events (one still open ranged ``OPEN_SPAN_S`` past its
        lock): sent once, at the end."""
        a = self.analysis()
        for key, (lo, hi) in signal_ranges(rec).items():
            old = self.ranges.get(key)
            self.ranges[key] = (lo, hi) if old is None else (min(lo, old[0]), max(hi, old[1]))
        spans = event_spans(a) if a is not None else []
        spans += [EventSpan(i, max(0.0, ev.t_lock_s - 0.1), ev.t_lock_s + OPEN_SPAN_S) for i, ev in self.opened.items()]
        spans.sort(key=lambda s: s.index)
        rr.send_blueprint(build_blueprint(Layout(spans, dict(self.ranges))), make_active=True, make_default=True,
                          recording=self.stream)

    def summary(self) -> None:
        """Rewrites the summary document: the finished events' summary and the live estimates so far."""
        a = self.analysis()
        text = summary_markdown(a) if a is not None else "# live"
        if self.live_lines:
            text += "\n\n## Live (estimates on the data so far)\n" + "\n".join(
                f"- {line}" for _, line in sorted(self.live_lines.items()))
        rr.log(SUMMARY, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True, recording=self.stream)


def live_blueprint():
    """The layout while the session runs, sent once: the "live" tab (the open event's ring speed with
    the model so far, its sigma so far, both over the last LIVE_SPAN_S; its sigma(v) picture and v*
    so far), the summary and events, and the whole-log signals below."""
    import rerun.blueprint as rrb

    from .blueprint import _series, _signal_view

    lo, hi = rrb.TimeRangeBoundary.cursor_relative(seconds=-LIVE_SPAN_S), rrb.TimeRangeBoundary.cursor_relative(seconds=0)
    rng = {"axis_x": rrb.TimeAxis(view_range=rrb.TimeRange(start=lo, end=hi)),
           "time_ranges": rrb.VisibleTimeRange(TIMELINE, start=lo, end=hi)}
    times = rrb.Vertical(
        _series("ring speed [rad/s]: measured blue, model so far red", contents=[f"{SIGNALS}/{RING}",
                                                                                  f"{LIVE}/{RING}/**"], **rng),
        _series("growth rate σ [1/s]: so far brown, final blue", contents=[f"{LIVE}/{SIGMA}/**"], **rng),
        row_shares=[1.4, 1.0])
    picture = rrb.Spatial2DView(name="σ(v): model red, data blue", origin=f"{LIVE}/{SIGMA_OF_SPEED}")
    tabs = [rrb.Horizontal(times, picture, column_shares=[3, 2], name="live"),
            rrb.Horizontal(rrb.TextDocumentView(name="Summary", origin=SUMMARY),
                           rrb.TextLogView(name="Events", origin=EVENTS), column_shares=[3, 2], name="summary")]
    bottom = rrb.Tabs(*(_signal_view(k, {}) for k in SIGNAL_VIEWS), active_tab=0)
    return rrb.Blueprint(rrb.Vertical(rrb.Tabs(*tabs, active_tab=0), bottom, row_shares=[4, 1]),
                         rrb.TimePanel(timeline=TIMELINE, state="collapsed"), collapse_panels=True)


@dataclass(frozen=True)
class _Column:
    """An arrow array made here, in the shape ``rr.send_columns`` takes (its TimeColumnLike /
    ComponentColumn protocol): cheaper than the archetype's conversions for many small chunks."""
    key: object  # the timeline's name, or the component's descriptor
    array: object

    def timeline_name(self):
        return self.key

    def component_descriptor(self):
        return self.key

    def as_arrow_array(self):
        return self.array


_SCALARS = None  # the Scalars component's descriptor, made once
_OFFSETS: dict = {}  # n -> the list offsets 0..n (int32 arrow) of n one-value rows


def _arrow(kind, values: np.ndarray):
    """A numpy array without nulls as an arrow array of ``kind``, on the same memory (no
    conversion pass: pyarrow's from-numpy route looks at the dtype's time zone per call)."""
    return pa.Array.from_buffers(kind, values.size, [None, pa.py_buffer(values)])


def fast_scalars(stream, path: str, t_s: np.ndarray, values: np.ndarray, *, epoch_s: float) -> None:
    """``send.scalars`` for a short series: the same timelines (log time, and wall clock for a log
    with absolute times) and component, as one chunk."""
    global _SCALARS
    if _SCALARS is None:
        _SCALARS = next(iter(rr.Scalars.columns(scalars=[0.0]))).component_descriptor()
    t_s = np.asarray(t_s, np.float64)
    n = t_s.size
    idx = [_Column(TIMELINE, _arrow(pa.duration("ns"), (t_s * 1e9).astype(np.int64)))]
    if epoch_s > ABSOLUTE_AFTER_S:
        idx.append(_Column(WALL_TIMELINE, _arrow(pa.timestamp("ns"), ((epoch_s + t_s) * 1e9).astype(np.int64))))
    offsets = _OFFSETS.get(n)
    if offsets is None:
        offsets = pa.array(np.arange(n + 1, dtype=np.int32))
        if n <= 4096:
            _OFFSETS[n] = offsets
    values = np.ascontiguousarray(values, np.float64)
    col = _Column(_SCALARS, pa.ListArray.from_arrays(offsets, _arrow(pa.float64(), values)))
    rr.send_columns(path, indexes=idx, columns=[col], recording=stream)


def _live_line(c) -> str:
    vs = c.v_star
    if vs.v_star_mps is not None:
        ci = f" (95 % {vs.ci_mps[0]:.2f}-{vs.ci_mps[1]:.2f})" if vs.ci_mps else ""
        what = f"v* measured {vs.v_star_mps:.2f} m/s{ci}"
    elif vs.bound_mps is not None:
        what = f"v* {'>=' if str(vs.status) == 'above' else '<='} {vs.bound_mps:.2f} m/s"
    else:
        what = "v* not yet"
    model = f", model {c.v_star_model_mps:.2f} m/s" if c.v_star_model_mps is not None else ""
    return f"event {c.index}: {what}{model} [{vs.status}], data to t = {c.t_to_s:.2f} s"
