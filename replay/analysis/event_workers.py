"""The events of a long log (read in its events' spans: ``Recording.spans``) analyzed side by side
in processes: a worker process (spawned, so a caller's threads are never forked) takes events from
the end of the list while the caller takes them from its start, so the worker's start-up (imports
and the compiled kernels' load, ~1.5 s) costs nothing when the events are few, and 100 events take
half the time on two cores.

A worker gets only the rows of its event's span (the event's row indices shifted to them) and gives
back the ``EventAnalysis`` with the event as the caller found it: the same code on the same rows
(BLAS on one thread: replay/startup.py), so the same numbers as in the caller
(tests/replay/test_spans.py). Assumed: an event's analysis reads only rows of its span (what a
span read holds of it is all that the whole-log read gives; an event not inside one span is
analyzed by the caller).
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np

MIN_EVENTS = 20  # fewer: all in the caller (a worker starts in 1.5-3 s; an event of the sample rig takes ~0.3 s)


def worker_count(rec, n_events: int, workers: int | None) -> int:
    """Worker processes for ``n_events`` of ``rec``: none unless it was read in spans with
    MIN_EVENTS events or more; ``workers``, or (None) one fewer than the cores when the main
    module is safe to import again (``_main_is_safe``)."""
    if rec.spans is None or n_events < MIN_EVENTS:
        return 0
    if workers is None:
        return max(0, (os.cpu_count() or 1) - 1) if _main_is_safe() else 0
    return workers


def _main_is_safe() -> bool:
    """A spawned process imports the caller's main script again (running it, unless it is guarded by
    ``if __name__ == "__main__"``): assumed safe only for none (``python -c``, a notebook) and the
    rigreplay program's own (``python -m rigreplay...``, the ``rigreplay`` script); another script
    gets workers when it asks (``AnalysisOptions.event_workers``)."""
    import sys
    from pathlib import Path

    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    file = getattr(main, "__file__", None)
    return file is None or (spec is not None and spec.name.startswith("rigreplay.")) or Path(file).name == "rigreplay"


def analyze_events(one, tire, rig, rec, events: list, opt, *, workers: int) -> list:
    """``one(tire, rig, frame, event, opt)`` of each event, in order: the caller from the front,
    ``workers`` processes from the back (see the module doc)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    f = rec.frame
    pieces = [_piece(f, rec.spans, ev) for ev in events]
    out: list = [None] * len(events)
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        far = [k for k in reversed(range(len(events))) if pieces[k] is not None]
        futures = {k: pool.submit(_run, one, tire, rig, *pieces[k], opt) for k in far}
        for k, ev in enumerate(events):
            fut = futures.get(k)
            if fut is not None and not fut.cancel():  # taken by a worker
                try:
                    out[k] = dataclasses.replace(fut.result(), event=ev)
                    continue
                except BrokenProcessPool:  # the worker died (killed, out of memory): the rest here
                    pass
            out[k] = one(tire, rig, f, ev, opt)
    return out


def _piece(frame, spans: np.ndarray, ev):
    """(the rows of the event's span, the event with its rows counted from there), or None when
    the event is not inside one span."""
    t = frame["t_s"].to_numpy()
    k = int(np.searchsorted(spans[:, 1], t[ev.i_lock], side="right"))
    if k >= spans.shape[0]:
        return None
    lo, hi = np.searchsorted(t, spans[k], side="left").tolist()
    if not lo <= min(ev.i_lock, ev.i_rest) or ev.i_end > hi:
        return None
    shifted = dataclasses.replace(ev, i_lock=ev.i_lock - lo, i_end=ev.i_end - lo, i_rest=ev.i_rest - lo)
    return frame.slice(lo, hi - lo), shifted


def _run(one, tire, rig, frame, ev, opt):
    return one(tire, rig, frame, ev, opt)
