"""The analysis a live session hands to its worker process (so that the bus, the decoding and the
viewer never wait for it): the causal estimate of an event so far (``causal``: the same estimator
as offline, on the data up to now, as ``analysis.incremental`` does), the model alongside from the
hub's rest to now (``model_so_far``), and the event's offline analysis once its drum has stopped
(``final``: ``analyze`` on the window, which is the analysis of the recorded file).

Each job takes and returns plain data objects (pickled to and from the worker)."""
from __future__ import annotations

import dataclasses
import math
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..analysis.analyze import AnalysisOptions, EventAnalysis, analyze, event_slice
from ..analysis.oscillation import GrowthSeries, VStar
from ..analysis.picture import SigmaOfSpeed, picture
from ..analysis.model_alongside import ModelRun
from ..errors import LiveError


@dataclass(frozen=True)
class EventData:
    """An open event's data from the hub's rest to now (``event_slice``), for ``causal``."""
    index: int
    t_s: np.ndarray
    ring_radps: np.ndarray
    drum_mps: np.ndarray
    load_n: np.ndarray
    v_max_mps: float  # the picture's speed axis: the speed at the brake (or the lock)


@dataclass(frozen=True)
class Causal:
    """The estimate on an event's data so far."""
    index: int
    t_to_s: float  # the data it saw end here (log time)
    growth: GrowthSeries
    v_star: VStar
    v_star_model_mps: float | None
    picture: SigmaOfSpeed
    compute_s: float


@dataclass(frozen=True)
class ModelSoFar:
    """The model alongside an open event from the hub's rest to now (``model_so_far``'s result)."""
    index: int
    run: ModelRun


def event_data(rec, ev, index: int, opt: AnalysisOptions) -> EventData:
    """Event ``ev`` of the window ``rec``, from the hub's rest to now, as ``causal`` takes it (the
    speed axis up to 0.5 m/s over the speed at the brake or the lock)."""
    f = rec.frame
    sl = event_slice(f, ev, opt.oscillation)
    col = {c: f[c].to_numpy()[sl].copy() for c in ("t_s", "ring_speed_radps", "dyno_speed_mps", "normal_load_n")}
    return EventData(index, col["t_s"], col["ring_speed_radps"], col["dyno_speed_mps"], col["normal_load_n"],
                     float(max(ev.v_brake_mps or 0.0, ev.v_lock_mps)) + 0.5)


# the causal estimates' mode model and model v* by event and load (the worker's; the load's mean so
# far moves by less than LOAD_STEP between estimates most of the time): the estimator itself runs
# on every estimate's data, these two only when the load moved
LOAD_STEP = 0.002  # relative
_MODELS: dict = {}


def _load_key(load_n: float) -> int:
    return round(math.log(max(load_n, 1e-9)) / LOAD_STEP)


def _cached(key, make):
    if key not in _MODELS:
        if len(_MODELS) > 64:
            _MODELS.clear()
        _MODELS[key] = make()
    return _MODELS[key]


def causal(tire, rig, opt: AnalysisOptions, d: EventData) -> Causal:
    """The estimate ``analyze`` makes, on the data so far (``t_to_s``: the log goes on); the mode
    model at the event's mean load so far (to within ``LOAD_STEP``)."""
    from ..analysis.estimator import estimate
    from ..analysis.mode_model import mode_model
    from ..analysis.model_alongside import v_star_model

    t0 = time.perf_counter()
    fin = np.isfinite(d.load_n)
    load = float(np.mean(d.load_n[fin])) if fin.any() else rig.normal_load_n
    v_max = float(np.nanmax(d.drum_mps)) if np.isfinite(d.drum_mps).any() else 1.0
    mm = _cached(("mode", d.index, _load_key(load), round(v_max, 2)),
                 lambda: mode_model(tire, rig, model=opt.model.model, normal_load_n=load, v_max_mps=v_max))
    est = estimate(d.t_s, d.ring_radps, d.t_s, d.drum_mps, mm, opt.oscillation, t_to_s=float(d.t_s[-1]))
    if fin.any():
        sd = float(np.std(d.load_n[fin]))
        v_model = _cached(("v*", d.index, _load_key(load), _load_key(sd + 1.0)),
                          lambda: v_star_model(tire, rig, d.load_n, model=opt.model.model)[0])
    else:
        v_model = None
    vs = est.v_star
    pic = picture(d.v_max_mps, mm, est, v_model, vs)
    return Causal(d.index, float(d.t_s[-1]), est.growth, vs, v_model, pic, time.perf_counter() - t0)


def model_so_far(tire, rig, opt: AnalysisOptions, frame, i_rest: int, upto: int, index: int) -> ModelSoFar:
    """The model alongside (driven by the measured drum speed and load, seeded at the rest) to now."""
    from ..analysis.model_alongside import run_alongside

    return ModelSoFar(index, run_alongside(tire, rig, frame, i_rest, upto, opt.model))


def final(tire, rig, opt: AnalysisOptions, rec, t_lock_s: float, index: int) -> tuple[list[EventAnalysis], list[str]]:
    """The offline analysis of the window: its event (the one locked at ``t_lock_s``) numbered as
    the session counts it, and the analysis's notes."""
    a = analyze(rec, tire, rig, opt)
    out = [dataclasses.replace(ea, event=dataclasses.replace(ea.event, index=index))
           for ea in a.events if abs(ea.event.t_lock_s - t_lock_s) < 0.5]
    return out, list(a.notes)


# the model-and-final worker yields the cores to the session (the bus, the viewer's samples) and to
# the estimates (whose v* is awaited: at nice 10 they waited up to a second for a core under load)
SLOW_WORKER_NICE = 10


def _warm(nice: int = 0) -> None:
    """The worker's start: its priority, the analysis imported (and its compiled kernels loaded)
    before the first lock."""
    import contextlib
    import os

    if nice:
        with contextlib.suppress(OSError, AttributeError):  # not allowed, or no nice (Windows)
            os.nice(nice)
    from ..analysis import estimator, model_alongside  # noqa: F401


def warm(tire, rig, opt: AnalysisOptions) -> None:
    """One causal estimate on a made-up second of a decaying ring oscillation: every kernel the
    estimates use is loaded before the first lock (the first v* then comes as fast as the later)."""
    t = np.arange(1000) * 1e-3
    ring = 0.5 * np.exp(-2.0 * t) * np.sin(2 * np.pi * 15.0 * t) + 1e-3 * np.cos(2 * np.pi * 170.0 * t)
    d = EventData(-1, t, ring, np.linspace(8.0, 6.0, t.size), np.full(t.size, float(rig.normal_load_n)), 8.5)
    import contextlib

    with contextlib.suppress(Exception):  # a warm-up only: the real estimates say what fails
        causal(tire, rig, opt, d)
    _MODELS.clear()


class Inline:
    """An executor that runs each job at once in the caller (``workers=0``: tests, one core)."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Runs ``fn(*args, **kwargs)`` now: a done future with its result, or with its exception."""
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:  # handed over as the future's, like a pool's
            fut.set_exception(exc)
        return fut

    def shutdown(self, wait: bool = True, **_) -> None:
        """Nothing to shut down (as an executor's ``shutdown``)."""
        pass


def executor(workers: int, *, nice: int = 0):
    """One worker process (spawned: the session's threads are not forked) at ``nice``, or ``Inline``."""
    if workers <= 0:
        return Inline()
    import multiprocessing

    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    pool.submit(_warm, nice)
    return pool


def result_of(fut: Future):
    """A job's result; a worker that died is a ``LiveError``."""
    from concurrent.futures.process import BrokenProcessPool

    try:
        return fut.result()
    except BrokenProcessPool as exc:
        raise LiveError("worker", f"the analysis worker process ended ({exc})") from None
