"""Braking events in a recording: brake apply -> wheel lock -> hub at rest -> drum stop.

An event is found where the hub speed (smoothed over a few ms) is ~0 while the drum still
turns and the brake is on, confirmed by the hub's mean speed staying ~0 over the next
``confirm_s`` (a locked hub on a compliant suspension keeps oscillating about zero, so the
instantaneous speed is not a test); the drum stop is when the drum speed falls below
``stop_speed_mps``. Without a brake channel the apply is taken from the hub itself: the last
time before the lock that it rolled freely with the drum (its speed the drum's over the rolling
radius, to ``free_roll_tolerance``; ``hub_rest.apply_from_hub``), so that the approach to rest is found
as with a brake channel.

The lock is a transition, not an instant: a brake may stop the hub abruptly or let it creep to
rest along an exponential approach (tens to hundreds of ms) while the ring swings about it.
Two times are reported:

- ``t_lock_s``: the first time after the apply that the smoothed hub speed falls below
  ``lock_speed_radps`` (the wheel is as good as locked);
- ``t_rest_s``: when the hub has come to rest, i.e. the approach has ended: the last sample
  before the hub leaves its approach (it rises above its running minimum or below zero by a
  band: the hub, released onto the suspension, is kicked by the sidewall torque), or, where it
  never does, the first sample within the band of zero (first of all on a rigid suspension, which
  holds the hub without a kick: ``release_kick``, set from the rig file by ``analyze``). The band is
  ``max(rest_band_fraction x lock_speed_radps, rest_noise_factor x the hub's noise,
  rest_quantum_factor x its quantum)`` (a toothed wheel reads in steps of a tooth per sample, and
  0 once the hub turns less: a channel that says nothing of a creeping hub). A hub
  that swings back above ``rebound_fraction`` x its speed at the apply afterwards, and not about
  zero (the kick of a suspension swings both ways), was not at rest (the brake slipped: the
  sidewall's torque drove it back up): the approach is sought again after that rebound (assumption, a parameter: a hub carried by the suspension swings well below
  the speed it rolled at).

From ``t_rest_s`` on the wheel is held by the brake and carried by the suspension: the locked
model describes that phase, so the model alongside, the v* estimate and ``fit`` all start there
(``i_rest``, the first row ``settle_s`` after ``t_rest_s``: the rest is located on a sampled,
perhaps filtered hub channel to within a few ms, and the approach's last samples are not the
locked model's; assumption, a parameter). The rule needs no knowledge of the approach's shape: an abrupt stop, an
exponential creep and a toothed-wheel sensor that reads 0 once the hub's swing is under a tooth
all end the approach at the moment the hub stops approaching zero.
Thresholds are parameters (``EventOptions``): rigs differ in encoder resolution.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numba as nb
import numpy as np

from ...decoders.recording import Recording
from ...models.jit_cache import announce_compiling
from .hub_rest import apply_from_hub, rest_after, smoothed

announce_compiling()


@dataclass(frozen=True)
class EventOptions:
    """The thresholds that find an event and its times (module doc); ``for_rig`` sets
    ``release_kick`` from the rig file."""
    lock_speed_radps: float = 0.5  # hub (smoothed) slower than this = the moment of lock
    smooth_s: float = 0.004  # smoothing of the hub speed for that test
    confirm_s: float = 0.1  # ... and its mean over this long after must stay below locked_mean_radps
    locked_mean_radps: float = 1.0
    moving_drum_mps: float = 0.5  # the drum still turns (else a stop, not a lock)
    stop_speed_mps: float = 0.05  # the drum has stopped
    brake_on_nm: float = 20.0  # brake torque above this = applied
    brake_on_pa: float = 2e4  # or brake pressure above this (0.2 bar)
    rest_band_fraction: float = 0.1  # the hub at rest: within this x lock_speed_radps of zero ...
    rest_noise_factor: float = 6.0  # ... or this x its noise ...
    rest_smooth_s: float = 0.006  # the approach's end is sought on the hub's trailing mean over this long
    rest_quantum_factor: float = 1.5  # ... or this x its quantum (a toothed wheel's tooth per sample), the largest
    approach_fraction: float = 0.1  # the approach to rest is sought from the hub below this x its speed at the apply
    max_approach_s: float = 1.0  # ... for at most this long
    rebound_fraction: float = 0.6  # a hub that swings back above this x its speed at the apply was not at rest
    release_kick: bool = True  # the hub is released onto a compliant suspension (kicked); False: held rigidly
    settle_s: float = 0.01  # the analyses start this long after the hub came to rest (see the module doc)
    # no brake channel: the apply from the hub itself (``hub_rest.apply_from_hub``)
    apply_smooth_s: float = 0.02  # the hub speed's mean over this long (a toothed wheel's steps averaged)
    free_roll_tolerance: float = 0.03  # rolling freely: within this share of the drum's speed / the rolling radius
    min_free_s: float = 0.05  # ... for at least this long


@dataclass(frozen=True)
class BrakingEvent:
    """One braking event: its times (log s) from the apply to the drum stop, the drum speeds at
    the apply, lock and rest, and its rows in the recording frame (``i_rest`` to ``i_end``: what
    the model alongside and the estimate read)."""
    index: int
    t_brake_s: float | None
    t_lock_s: float  # the smoothed hub speed falls below lock_speed_radps
    t_stop_s: float | None  # None: the log ends while the drum still turns
    v_lock_mps: float
    v_brake_mps: float | None  # drum speed when the brake was applied: the test's v0
    i_lock: int  # row of the lock in the recording frame
    i_end: int  # row after the last of the event (stop, or end of log)
    t_rest_s: float  # the hub has come to rest (the approach has ended): the locked phase starts
    i_rest: int  # the row settle_s after it: where the model alongside, the estimate and the fit start
    v_rest_mps: float  # the drum speed when the hub came to rest: the highest speed the locked phase sees


def for_rig(opt: EventOptions, rig) -> EventOptions:
    """The options for a log of this rig: how its hub comes to rest (kicked on a compliant
    suspension, held on a rigid one)."""
    return dataclasses.replace(opt, release_kick=rig.suspension != "rigid")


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
    """The braking events of a recording, in time order: brake applied, hub locked
    (``t_lock_s``), hub at rest (``t_rest_s``, by ``opt``: see ``for_rig``), drum stopped or log ended.
    Returns a list of ``BrakingEvent`` (empty when the log has none)."""
    f = rec.frame
    t = f["t_s"].to_numpy()
    v = f["dyno_speed_mps"].to_numpy()
    w = f["wheel_speed_radps"].to_numpy()
    brake = _brake_on(f, opt)
    dt = max(_median_step(t), 1e-9)
    n_s = max(1, int(round(opt.smooth_s / dt)))
    n_c = max(1, int(round(opt.confirm_s / dt)))
    locked, spun_up = lock_masks(np.ascontiguousarray(w, np.float64), np.ascontiguousarray(v, np.float64),
                                 brake if brake is not None else np.zeros(t.size, np.bool_), brake is not None,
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
            free = apply_from_hub(t, v, w, i, j, n_s, opt)
            t_brake = float(t[free]) if free is not None else None
        if brake is not None:
            t_brake = _apply_time(rec, float(t[j]), opt) or t_brake
        v_brake = float(np.interp(t_brake, t_fin, v_fin)) if t_brake is not None else None
        lo = max(0, min(j, int(np.searchsorted(t, t_brake)) if t_brake is not None else j))
        i_rest = rest_after(w, lo, j, end, int(round(opt.max_approach_s / dt)), max(1, int(round(opt.rest_smooth_s / dt))),
                             opt)
        i_lock = min(_lock_onset(w, lo, j, n_s, opt), i_rest)
        i_start = min(max(i_rest, int(np.searchsorted(t, t[i_rest] + opt.settle_s))), max(i_rest, end - 1))
        events.append(BrakingEvent(len(events), t_brake, float(t[i_lock]), t_stop, float(v[i_lock]), v_brake,
                                   i_lock, end, float(t[i_rest]), i_start, float(v[i_rest])))
        # next event: the drum must spin up again (hub free) before another lock counts
        nxt = _first(spun_up, end)
        if nxt is None:
            break
        i = nxt
    return events


# brake role -> the threshold above which it is applied
_BRAKE_ON = {"brake_torque_nm": lambda o: o.brake_on_nm, "brake_pressure_pa": lambda o: o.brake_on_pa}


def _apply_time(rec: Recording, t_lock_s: float, opt: EventOptions) -> float | None:
    """The apply from the brake channel's own samples (not the aligned frame, where a slow
    channel is interpolated onto the ring's rows and crosses the threshold early): the first
    sample above the threshold after the last one at or below it before the lock; the earliest
    over the brake roles."""
    found = []
    for role, on in _BRAKE_ON.items():
        s = rec.series.get(role)
        if s is None or s.height < 2:
            continue
        t, x = s["t_s"].to_numpy(), s["value"].to_numpy()
        before = t <= t_lock_s
        off = np.flatnonzero(before & ~(np.nan_to_num(x, nan=-np.inf) > on(opt)))
        if off.size and off[-1] + 1 < t.size:
            found.append(float(t[off[-1] + 1]))
    return min(found) if found else None


def _lock_onset(w, lo: int, j: int, n_s: int, opt: EventOptions) -> int:
    """The first row from ``lo`` (the apply) to the confirmed lock ``j`` from which the smoothed
    hub speed stays below lock_speed_radps (a hard lock is confirmed late when the hub's own swing
    on the suspension keeps its mean up: the lock is when it first got there)."""
    below = np.abs(smoothed(w, lo, j + 1, n_s)) < opt.lock_speed_radps
    free = np.flatnonzero(~below)
    return lo + min(int(free[-1]) + 1 if free.size else 0, j - lo)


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
