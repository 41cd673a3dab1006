"""A live session: the bus's frames in, a batch each ``tick_s``; out, what happened in that batch
(a ``Tick``: the window's Recording for the new samples, the events whose lock was confirmed,
the causal estimates and model runs that came back, the events whose drum stopped with their
offline analysis). Events are found causally, by the offline rule (``find_events``) on the data so
far; from the hub's rest the estimator runs on the event's data so far every
``estimate_every_s`` and the model alongside every ``model_every_s``; when the drum stops the
window goes to ``analyze`` — the analysis of the recorded file — and is let go up to the stop.
The heavy work runs in a worker process (``jobs``); the session only submits and collects."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from itertools import compress
from operator import attrgetter

import numpy as np

from ...decoders.recording import Recording
from ..analysis.analyze import DEFAULT_OPTIONS, Analysis, AnalysisOptions, EventAnalysis
from ..analysis.events import BrakingEvent, find_events, for_rig
from . import jobs
from .source import raw_frames
from .window import Samples, Window


_TIMESTAMP, _ID = attrgetter("timestamp"), attrgetter("arbitration_id")


@dataclass(frozen=True)
class LiveOptions:
    """How a live session runs: its tick and how the bus is read, how often events are sought,
    estimated and modelled (s), the workers, and the analysis options."""
    tick_s: float = 0.05  # a batch of frames is drained, decoded and sent this often
    receive: str = "direct"  # the bus read by bus.recv in the session's thread, or "notifier" (python-can's thread)
    detect_every_s: float = 0.2  # the events are sought on the window this often
    show_s: float = 0.3  # in between, the Recording of the last this long (longer than the output's interval)
    history_s: float = 3.0  # before a lock, the window keeps this much (the brake's apply lies in it)
    estimate_every_s: float = 0.1  # the causal estimate of an open event, at most this often (wall clock): the
    # next is sent with the newest data as soon as the last is back ...
    estimate_settled_every_s: float = 0.5  # ... and this often once v* has been measured twice alike
    settled_mps: float = 0.05  # "alike": two v* measured within this
    model_every_s: float | None = None  # the model alongside of an open event again this often (None: once,
    # when the seed window after the rest is in; the whole run comes with the final result)
    max_event_s: float = 600.0  # an event open longer is analyzed as it stands (memory stays bounded)
    workers: int = 1  # 1: two analysis worker processes (causal estimates; model and final); 0: in the session
    keep_events: int = 20  # the last events kept whole (the .rrd summary); older ones as their results only
    analysis: AnalysisOptions = DEFAULT_OPTIONS


@dataclass
class _Open:
    index: int
    event: BrakingEvent  # rows of the current window (no trim while an event is open)
    next_estimate: float = 0.0  # monotonic clock
    next_model: float = 0.0
    causal: object = None  # the pending Future
    model: object = None
    last_v_star_mps: float | None = None  # the last estimate's v* (None: none yet)
    settled: bool = False  # two estimates in a row measured v* alike: estimated less often


@dataclass(frozen=True)
class Finished:
    """An event whose drum stopped: the window it was analyzed on and its offline analysis."""
    recording: Recording  # the window the analysis ran on (its rows are the event's)
    analysis: EventAnalysis


@dataclass
class Tick:
    """What one batch of frames (``LiveSession.step``) gave: the window's Recording or newest samples,
    the events opened, the estimates and model runs back, the events finished."""
    recording: Recording | None
    frames: int  # frames in this batch
    bus_t_s: object = None  # their bus timestamps (numpy; the latency is measured from them)
    samples: Samples | None = None  # each role's samples as arrays: between the searches the newest (no
    # aligned frame, no Recording), at a search the whole window's (the Recording's series)
    opened: list[BrakingEvent] = field(default_factory=list)  # numbered as the session counts
    causal: list[jobs.Causal] = field(default_factory=list)
    models: list[jobs.ModelSoFar] = field(default_factory=list)
    finished: list[Finished] = field(default_factory=list)


class LiveSession:
    """The analysis of a bus's frames while the test runs: ``step`` takes each batch and gives a
    ``Tick``; ``close`` ends the session, ``result`` is what it found."""
    def __init__(self, window: Window, tire, rig, opt: LiveOptions = LiveOptions(), *, clock=time.monotonic):
        self.window, self.tire, self.rig, self.opt, self.clock = window, tire, rig, opt, clock
        self.events_opt = for_rig(opt.analysis.events, rig)
        # the causal estimates in a worker of their own: a model run or a final analysis (a second or
        # so) never holds up the v* of an event that is running
        self.pool = jobs.executor(opt.workers)  # normal priority: the v* so far is awaited
        self.slow_pool = jobs.executor(opt.workers, nice=jobs.SLOW_WORKER_NICE)
        if opt.workers > 0:
            self.pool.submit(jobs.warm, tire, rig, opt.analysis)
        warm_kernels(window, self.events_opt)
        import scipy.signal  # noqa: F401  (the spectrogram of an event's views: imported now, not when
        # the first drum stops - about a second of the results' thread, the first result waiting for it)
        self.open: _Open | None = None
        self.n_events = 0
        self.finals: list = []  # pending (Future, Recording) of events whose drum stopped
        self.finished: list[EventAnalysis] = []  # the last keep_events
        self.results: list = []  # every finished event's EventResult
        self.notes: list[str] = []
        self.recording: Recording | None = None  # the last whole window
        self.next_detect = 0.0
        self.first_v_star: dict[int, tuple[float, float]] = {}  # event -> (wall time, log time of its data)

    # ------------------------------------------------------------------ one batch
    def step(self, msgs, *, force: bool = False) -> Tick:
        """One batch of frames in; ``force``: seek the events now (the last batch)."""
        tick = Tick(None, len(msgs))
        if msgs:
            tick.bus_t_s = np.fromiter(map(_TIMESTAMP, msgs), np.float64, len(msgs))
            ids = self.window.ids
            known = msgs if ids is None else list(compress(msgs, map(ids.__contains__, map(_ID, msgs))))
            self.window.add(raw_frames(known), frames=len(msgs), t_last=float(tick.bus_t_s.max()))
        self._collect(tick, wait=False)
        now = self.clock()
        op = self.open
        # an estimate is back (a worker's): the next one now, on the newest data (in the session's own
        # process, workers=0, only at the searches: the bus waits while it runs)
        due = self.opt.workers > 0 and op is not None and op.causal is None and now >= op.next_estimate
        if self.window.frames and (now >= self.next_detect or self.window.t0 is None or force or due):
            self.next_detect = now + self.opt.detect_every_s
            rec = self.window.recording()
            if rec is not None and rec.frame.height > 10:
                self.recording = tick.recording = rec
                tick.samples = Samples(rec.series.arrays, rec.gaps)  # the whole window's, as arrays
                self._detect(rec, tick)
        elif self.window.t0 is not None and msgs:  # in between: only the newest samples, to show
            tick.samples = self.window.samples(last_s=self.opt.show_s)
        return tick

    def _detect(self, rec: Recording, tick: Tick) -> None:
        found = find_events(rec, self.events_opt)
        ev = found[0] if found else None
        if ev is not None and self.open is None:
            self.open = _Open(self.n_events, ev)
            self.n_events += 1
            tick.opened.append(_numbered(ev, self.open.index))
        op = self.open
        if op is None:
            self.window.trim(rec.duration_s - self.opt.history_s)
            return
        if ev is not None:
            op.event = ev
        ev = op.event
        too_long = rec.duration_s - ev.t_lock_s > self.opt.max_event_s
        if ev.t_stop_s is not None or too_long:
            self._finish(rec, op)
            self.window.trim(ev.t_stop_s if ev.t_stop_s is not None else rec.duration_s)
            return
        now = self.clock()
        if ev.i_end - ev.i_rest < 60:
            return
        if op.causal is None and now >= op.next_estimate:
            op.next_estimate = now + (self.opt.estimate_settled_every_s if op.settled else self.opt.estimate_every_s)
            op.causal = self.pool.submit(jobs.causal, self.tire, self.rig, self.opt.analysis,
                                         jobs.event_data(rec, ev, op.index, self.opt.analysis))
        seeded = rec.duration_s - ev.t_rest_s > self.opt.analysis.model.seed_window_s + 0.05
        if seeded and op.model is None and now >= op.next_model:
            op.next_model = now + self.opt.model_every_s if self.opt.model_every_s is not None else float("inf")
            op.model = self.slow_pool.submit(jobs.model_so_far, self.tire, self.rig, self.opt.analysis,
                                        rec.frame, ev.i_rest, rec.frame.height, op.index)

    def _finish(self, rec: Recording, op: _Open) -> None:
        fut = self.slow_pool.submit(jobs.final, self.tire, self.rig, self.opt.analysis, rec, op.event.t_lock_s, op.index)
        self.finals.append((fut, rec, op))
        self.open = None

    def _collect(self, tick: Tick, *, wait: bool) -> None:
        op = self.open
        pending = [op] if op is not None else []
        pending += [o for _, _, o in self.finals]
        for o in pending:  # an event's causal estimate and model run, when back
            if o.causal is not None and (wait or o.causal.done()):
                c = jobs.result_of(o.causal)
                o.causal = None
                tick.causal.append(c)
                v, was = c.v_star.v_star_mps, o.last_v_star_mps
                o.settled = v is not None and was is not None and abs(v - was) <= self.opt.settled_mps
                o.last_v_star_mps = v
                if c.v_star.v_star_mps is not None and c.index not in self.first_v_star:
                    self.first_v_star[c.index] = (time.time(), c.t_to_s)
            if o.model is not None and (wait or o.model.done()):
                tick.models.append(jobs.result_of(o.model))
                o.model = None
        keep = []
        for fut, rec, o in self.finals:
            if (wait or fut.done()) and o.causal is None and o.model is None:
                eas, notes = jobs.result_of(fut)
                tick.finished += [Finished(rec, ea) for ea in eas]
                self.finished = (self.finished + eas)[-self.opt.keep_events:]
                self.results += [ea.summary() for ea in eas]
                self.notes += [n for n in notes if n not in self.notes and not n.startswith("no braking")]
            else:
                keep.append((fut, rec, o))
        self.finals = keep

    # ------------------------------------------------------------------ the end
    def close(self) -> Tick:
        """The session ends (Ctrl-C, SIGTERM, the bus gone, the time up): an open event is analyzed
        as the data stand (the log ends mid-event), every pending job waited for."""
        tick = Tick(self.recording, 0)
        if self.open is not None and self.recording is not None:
            self._finish(self.recording, self.open)
        try:
            self._collect(tick, wait=True)
        finally:
            for pool in (self.pool, self.slow_pool):
                pool.shutdown(wait=False, cancel_futures=True)
        return tick

    def analysis(self) -> Analysis | None:
        """Everything finished so far as one ``Analysis`` (the summary, the JSON), on the last window."""
        if self.recording is None:
            return None
        events = sorted(self.finished, key=lambda ea: ea.event.index)
        notes = list(self.notes) or ([] if events else ["no braking event (no wheel lock while the drum turned)"])
        return Analysis(self.recording, self.tire, self.rig, events, notes, list(self.window.notes))

    def result(self):
        """Every finished event's result (``LogResult``: what ``--json`` prints), older ones too."""
        import dataclasses

        a = self.analysis()
        if a is None:
            return None
        s = a.summary()
        return dataclasses.replace(s, events=tuple(sorted(self.results, key=lambda e: e.event)))


def warm_kernels(window: Window, events_opt) -> None:
    """The compiled kernels the session itself calls (decoding, cleaning, alignment, the event
    search) loaded from numba's cache before the bus is read, on a made-up second of every DBC
    message in a throwaway window: at their first call they took ~0.8 s, and the first batch's frames
    waited for them (the first minute's latency tail)."""
    import contextlib

    import can

    fake = Window(window.db, window.cmap, source=window.source)
    msgs = [can.Message(timestamp=k * 0.01, arbitration_id=m.frame_id, is_extended_id=m.is_extended_frame,
                        data=bytes(m.length)) for k in range(100) for m in fake.decoder.messages]
    with contextlib.suppress(Exception):  # a warm-up only: the real batches say what fails
        fake.add(raw_frames(msgs))
        fake.samples(last_s=0.3)
        rec = fake.recording()
        if rec is not None:
            find_events(rec, events_opt)


def _numbered(ev: BrakingEvent, index: int) -> BrakingEvent:
    import dataclasses

    return dataclasses.replace(ev, index=index)
