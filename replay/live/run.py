"""The session's loop on a bus: each ``tick_s`` the frames that arrived go through the session and
out (``on_tick``). They are read by ``bus.recv`` in the session's own thread (``DirectInbox``,
``LiveOptions.receive = "direct"``), or by python-can's ``Notifier``, which hands every frame to
an ``Inbox`` (a BufferedReader) from a thread of its own (``"notifier"``); either hands each frame
to the recorder (its writer is a Listener) as it comes. The loop ends on ``stop()`` (Ctrl-C,
SIGTERM), a bus error, no frame for ``idle_stop_s`` or after ``duration_s``; however it ends, the
reading stops, the frames still waiting are processed, the session is closed (an open event
analyzed as it stands) and the recording closed under its final name."""
from __future__ import annotations

import time
from dataclasses import dataclass

import can

from ..analysis.events import BrakingEvent
from .source import DirectInbox, Inbox


# the interpreter's thread switch while the session runs (default 5 ms): the Notifier's thread,
# which waits on the bus, gets its turn within this, however busy the others are
SWITCH_INTERVAL_S = 0.001


@dataclass(frozen=True)
class RunEnd:
    """Why and where a session's run on the bus ended: the reason, the bus's error, the frames, the
    last frame's times (s) and the event that was open."""
    reason: str  # "stopped", "idle", "duration", "bus error"
    error: BaseException | None  # the bus's, when it went away
    frames: int  # frames the session received
    t_last_s: float | None  # log time of the last frame (seconds from the session's first sample)
    t_last_epoch_s: float | None  # its bus time
    open_event: BrakingEvent | None  # the event that was running when it ended (None: none)
    open_index: int | None = None


def run_bus(bus, session, *, on_tick, stop=lambda: False, recorder=None, idle_stop_s: float | None = None,
            duration_s: float | None = None) -> RunEnd:
    """Runs ``session`` on ``bus`` until ``stop()``, ``idle_stop_s`` without a frame, ``duration_s``
    (s) or a bus error, each tick's ``Tick`` to ``on_tick``; returns how it ended."""
    import gc
    import sys

    # what start-up made (modules, the compiled kernels, the DBC) is never garbage: out of the
    # collector's sight, so that a full collection, now and then, takes no tick's time
    gc.collect()
    gc.freeze()
    switch = sys.getswitchinterval()
    if session.opt.receive == "notifier":
        sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        return _run(bus, session, on_tick=on_tick, stop=stop, recorder=recorder, idle_stop_s=idle_stop_s,
                    duration_s=duration_s)
    finally:
        sys.setswitchinterval(switch)
        gc.unfreeze()


def _run(bus, session, *, on_tick, stop, recorder, idle_stop_s, duration_s) -> RunEnd:
    listeners = [recorder.listener] if recorder is not None else []
    notifier = None
    if session.opt.receive == "notifier":
        inbox = Inbox()
        notifier = can.Notifier(bus, [inbox, *listeners], timeout=0.05)
    else:
        inbox = DirectInbox(bus, listeners)
    tick_s = session.opt.tick_s
    start = last_frame = time.monotonic()
    deadline = start + tick_s
    reason = "stopped"
    try:
        while True:
            msgs = inbox.drain(deadline, stop=stop)
            now = time.monotonic()
            deadline = max(deadline + tick_s, now)  # ticks at their pace (a late one is not made up)
            if msgs:
                last_frame = now
            on_tick(session.step(msgs))
            if inbox.error is not None:
                reason = "bus error"
            elif stop():
                reason = "stopped"
            elif idle_stop_s is not None and session.window.frames and now - last_frame > idle_stop_s:
                reason = "idle"
            elif duration_s is not None and now - start > duration_s:
                reason = "duration"
            else:
                continue
            break
    except KeyboardInterrupt:  # a second Ctrl-C (the first only asks stop()), or one with no handler
        reason = "stopped"
    finally:
        if notifier is not None:
            notifier.stop(timeout=1.0)
        try:
            on_tick(session.step(inbox.drain(0.0), force=True))  # what arrived before the reading stopped
            op = session.open
            end = _end(session, reason, inbox.error, op)
            on_tick(session.close())
        finally:
            if recorder is not None:
                recorder.close()
    return end


def _end(session, reason: str, error, op) -> RunEnd:
    w = session.window
    t_last = None if w.t_last is None or w.t0 is None else w.t_last - w.t0
    return RunEnd(reason, error, w.frames, t_last, w.t_last, None if op is None else op.event,
                  None if op is None else op.index)
