"""A live session (``replay.live``) to Rerun: the same entities and blueprint as ``export``, sent as
they come — each role's new samples every tick, an event's lock in the text log and a tab of its
own, the causal sigma (``/event_i/sigma_per_s/live``), the sigma(v) picture and v* so far, the
model alongside so far (``/event_i/ring_speed_radps/model_live``), and, when the drum stops, the
event's full result (``send_event``) and the summary. Nothing is computed here."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import rerun as rr

from ..analysis.analyze import Analysis
from .blueprint import EventSpan, Layout, build_blueprint, event_spans, signal_ranges
from .layout import MODEL_UNDER, SUMMARY, TIMELINE, WALL_TIMELINE, event_root
from .plot2d import send_sigma_of_speed
from .send import (ABSOLUTE_AFTER_S, _with_gap_breaks, scalars, send_event, send_growth, send_properties, send_signal_styles,
                   send_text_log, style, summary_markdown)

OPEN_SPAN_S = 10.0  # an open event's tab shows this long after its lock until its drum stops
# rerun-sdk 0.41 keeps every blueprint it has built in memory (create_in_memory_blueprint: about
# 0.45 MB + 0.3 MB per tab each time, freed by nothing): while the session runs the blueprint is
# sent only when an event opens, with the tabs of the last LIVE_TABS finished events and the open
# one; the whole layout (every event kept) once more when the session ends
LIVE_TABS = 3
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
        self.live_growth: set[int] = set()
        self.opened: dict[int, object] = {}  # index -> BrakingEvent (open)
        self.ranges: dict[str, tuple[float, float]] = {}
        self.live_lines: dict[int, str] = {}
        self.next_summary = 0.0

    def tick(self, t) -> None:
        if self.failed is not None:
            raise self.failed
        fresh = t.recording
        rec = t.recording = t.recording or self.last
        if rec is None:
            return
        self.last = rec
        if not self.started:
            send_properties(self.stream, Analysis(rec, self.tire, self.rig, []))
            send_signal_styles(self.stream, rec)
            self.started = True
        now = time.monotonic()
        if now >= self.next_signals or t.finished:
            self.next_signals = now + self.signals_every_s
            if fresh is not None or getattr(t, "samples", None) is None:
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
        for c in t.causal:
            send_growth(self.stream, rec, c.index, c.growth, first=c.index not in self.live_growth, name="live")
            self.live_growth.add(c.index)
            send_sigma_of_speed(self.stream, f"{event_root(c.index)}/sigma_vs_speed", c.picture)
            self.live_lines[c.index] = _live_line(c)
        for m in t.models:
            path = f"{event_root(m.index)}/ring_speed_radps/model_live"
            style(self.stream, path, f"event {m.index}: ring speed model so far [rad/s]", MODEL_UNDER, width=4.0)
            scalars(self.stream, rec, path, m.run.t_s, m.run.ring_speed_radps)
        for f in t.finished:
            send_event(self.stream, f.recording, f.analysis)
            self.opened.pop(f.analysis.event.index, None)
            self.live_lines.pop(f.analysis.event.index, None)
        if t.opened:
            self.blueprint(rec, tabs=LIVE_TABS)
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

    def blueprint(self, rec, *, tabs: int | None = None) -> None:
        """The export's layout over the events so far (an open one ranged ``OPEN_SPAN_S`` past its
        lock); ``tabs``: only the last that many finished events."""
        a = self.analysis()
        for key, (lo, hi) in signal_ranges(rec).items():
            old = self.ranges.get(key)
            self.ranges[key] = (lo, hi) if old is None else (min(lo, old[0]), max(hi, old[1]))
        spans = event_spans(a) if a is not None else []
        if tabs is not None:
            spans = spans[max(0, len(spans) - tabs):]
        spans += [EventSpan(i, max(0.0, ev.t_lock_s - 0.1), ev.t_lock_s + OPEN_SPAN_S) for i, ev in self.opened.items()]
        spans.sort(key=lambda s: s.index)
        rr.send_blueprint(build_blueprint(Layout(spans, dict(self.ranges))), make_active=True, make_default=True,
                          recording=self.stream)

    def summary(self) -> None:
        a = self.analysis()
        text = summary_markdown(a) if a is not None else "# live"
        if self.live_lines:
            text += "\n\n## Live (estimates on the data so far)\n" + "\n".join(
                f"- {line}" for _, line in sorted(self.live_lines.items()))
        rr.log(SUMMARY, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True, recording=self.stream)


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


def fast_scalars(stream, path: str, t_s: np.ndarray, values: np.ndarray, *, epoch_s: float) -> None:
    """``send.scalars`` for a short series: the same timelines (log time, and wall clock for a log
    with absolute times) and component, as one chunk."""
    import pyarrow as pa

    global _SCALARS
    if _SCALARS is None:
        _SCALARS = next(iter(rr.Scalars.columns(scalars=[0.0]))).component_descriptor()
    t_s = np.asarray(t_s, np.float64)
    idx = [_Column(TIMELINE, pa.array((t_s * 1e9).astype("timedelta64[ns]"), pa.duration("ns")))]
    if epoch_s > ABSOLUTE_AFTER_S:
        idx.append(_Column(WALL_TIMELINE, pa.array(((epoch_s + t_s) * 1e9).astype("datetime64[ns]"), pa.timestamp("ns"))))
    offsets = pa.array(np.arange(t_s.size + 1, dtype=np.int32))
    col = _Column(_SCALARS, pa.ListArray.from_arrays(offsets, pa.array(np.asarray(values, np.float64))))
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
