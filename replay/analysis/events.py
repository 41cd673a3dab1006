"""Braking events in a recording: brake apply -> wheel lock -> drum stop.

Lock is the first moment after a brake apply at which the hub speed (smoothed over a few ms)
falls to ~0 while the drum still turns, confirmed by the hub's mean speed staying ~0 over the
next ``confirm_s`` (a locked hub on a compliant suspension keeps oscillating about zero, so
the instantaneous speed is not a test); the drum stop is when the drum speed falls below ``stop_speed_mps``. Without
a brake channel the apply is taken as the last time the hub turned freely before the lock.
Thresholds are parameters (``EventOptions``): rigs differ in encoder resolution.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ...decoders.recording import Recording
from ...models.jit_cache import announce_compiling

announce_compiling()


@dataclass(frozen=True)
class EventOptions:
    lock_speed_radps: float = 0.5  # hub (smoothed) slower than this = the moment of lock
    smooth_s: float = 0.004  # smoothing of the hub speed for that test
    confirm_s: float = 0.1  # ... and its mean over this long after must stay below locked_mean_radps
    locked_mean_radps: float = 1.0
    moving_drum_mps: float = 0.5  # the drum still turns (else a stop, not a lock)
    stop_speed_mps: float = 0.05  # the drum has stopped
    brake_on_nm: float = 20.0  # brake torque above this = applied
    brake_on_pa: float = 2e4  # or brake pressure above this (0.2 bar)


@dataclass(frozen=True)
class BrakingEvent:
    index: int
    t_brake_s: float | None
    t_lock_s: float
    t_stop_s: float | None  # None: the log ends while the drum still turns
    v_lock_mps: float
    v_brake_mps: float | None  # drum speed when the brake was applied: the test's v0
    i_lock: int  # row of the lock in the recording frame
    i_end: int  # row after the last of the event (stop, or end of log)


def _above(x: np.ndarray, threshold: float) -> np.ndarray:
    """``np.nan_to_num(x) > threshold`` without the copy (NaN counts as 0)."""
    out = x > threshold
    if threshold < 0:
        out |= np.isnan(x)
    return out


def _brake_on(frame, opt: EventOptions) -> np.ndarray | None:
    cols = []
    if "brake_torque_nm" in frame.columns:
        cols.append(_above(frame["brake_torque_nm"].to_numpy(), opt.brake_on_nm))
    if "brake_pressure_pa" in frame.columns:
        cols.append(_above(frame["brake_pressure_pa"].to_numpy(), opt.brake_on_pa))
    return np.logical_or.reduce(cols) if cols else None


@nb.njit(cache=True)
def _finite(x):
    if np.isnan(x):
        return 0.0
    if np.isinf(x):
        return 1.7976931348623157e308 if x > 0 else -1.7976931348623157e308
    return x


@nb.njit(cache=True)
def lock_masks(w, v, brake, use_brake, n_s, n_c, lock_speed, moving_drum, locked_mean):
    """(locked, spun_up) per row, in one pass and one whole-log temporary (the running sum):
    locked = the hub, smoothed over n_s rows (np.convolve 'same'), slower than lock_speed while
    the drum turns (and the brake is on), its mean over the next n_c rows below locked_mean;
    spun_up = that mean above 5 locked_mean (the hub turns freely again). NaN counts as 0."""
    n = w.size
    csum = np.empty(n + 1)
    csum[0] = 0.0
    for i in range(n):
        csum[i + 1] = csum[i] + _finite(w[i])
    locked = np.zeros(n, np.bool_)
    spun = np.zeros(n, np.bool_)
    inv = 1.0 / n_s
    half = (n_s - 1) // 2
    for i in range(n - n_c):
        ahead = abs(csum[i + n_c + 1] - csum[i + 1]) / n_c  # mean of the next n_c
        spun[i] = ahead > 5 * locked_mean
        if not ahead < locked_mean:
            continue
        acc = 0.0
        for j in range(n_s):
            k = i + half - j
            if 0 <= k < n:
                acc += _finite(w[k]) * inv
        locked[i] = abs(acc) < lock_speed and _finite(v[i]) > moving_drum and (brake[i] or not use_brake)
    return locked, spun


def _median_step(t: np.ndarray) -> float:
    d = np.diff(t)
    if d.size == 0:
        return float("nan")
    k = d.size // 2
    d.partition([k - 1, k] if d.size % 2 == 0 else k)  # in place: np.median without its copy
    return float(0.5 * (d[k - 1] + d[k])) if d.size % 2 == 0 else float(d[k])


def find_events(rec: Recording, opt: EventOptions = EventOptions()) -> list[BrakingEvent]:
    f = rec.frame
    t = f["t_s"].to_numpy()
    v = f["dyno_speed_mps"].to_numpy()
    w = f["wheel_speed_radps"].to_numpy()
    brake = _brake_on(f, opt)
    dt = max(_median_step(t), 1e-9)
    n_s = max(1, int(round(opt.smooth_s / dt)))
    n_c = max(1, int(round(opt.confirm_s / dt)))
    locked, spun_up = lock_masks(np.ascontiguousarray(w, np.float64), np.ascontiguousarray(v, np.float64),
                                 brake if brake is not None else np.zeros(1, np.bool_), brake is not None,
                                 n_s, n_c, opt.lock_speed_radps, opt.moving_drum_mps, opt.locked_mean_radps)
    events: list[BrakingEvent] = []
    # whole-log arrays made once (a 1-hour log has millions of rows: no copies per event)
    v_stop = np.nan_to_num(v, nan=np.inf) < opt.stop_speed_mps
    fin = np.isfinite(v)
    t_fin, v_fin = t[fin], v[fin]
    i = 0
    n = t.size
    while i < n:
        j = _first(locked, i)
        if j is None:
            break
        stop = _first(v_stop, j)
        end = n if stop is None else stop
        t_stop = None if stop is None else float(t[stop])
        t_brake = None
        if brake is not None:
            on_from = _last(~brake[:j])
            t_brake = float(t[on_from + 1]) if on_from is not None else float(t[0])
        else:
            free = _last(np.abs(w[:j]) > 2 * opt.lock_speed_radps)
            t_brake = float(t[free]) if free is not None else None
        v_brake = float(np.interp(t_brake, t_fin, v_fin)) if t_brake is not None else None
        events.append(BrakingEvent(len(events), t_brake, float(t[j]), t_stop, float(v[j]), v_brake, j, end))
        # next event: the drum must spin up again (hub free) before another lock counts
        nxt = _first(spun_up, end)
        if nxt is None:
            break
        i = nxt
    return events


def _first(mask: np.ndarray, start: int = 0) -> int | None:
    """Index of the first True of ``mask`` at or after ``start`` (None: none), without an index array."""
    if start >= mask.size:
        return None
    k = int(np.argmax(mask[start:]))
    return start + k if mask[start + k] else None


def _last(mask: np.ndarray) -> int | None:
    """Index of the last True of ``mask`` (None: none)."""
    if mask.size == 0:
        return None
    k = int(np.argmax(mask[::-1]))
    return mask.size - 1 - k if mask[mask.size - 1 - k] else None
