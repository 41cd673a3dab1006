"""Where a braked hub's approach to rest ends, and where it last rolled freely (events.py's module
doc gives the rules; ``EventOptions`` the thresholds). Kept apart from the event search: these read
one event's hub samples, whatever their sensor (a fine encoder, a toothed wheel of a few dozen teeth
that reads 0 in most samples while the hub still creeps, a hub clipped at its range)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # (events.py imports this module)
    from .events import EventOptions


def smoothed(w: np.ndarray, lo: int, hi: int, n_s: int) -> np.ndarray:
    """The hub speed over rows [lo, hi) smoothed over n_s rows (NaN as 0, as lock_masks)."""
    x = np.nan_to_num(w[lo:hi])
    return np.convolve(x, np.ones(n_s) / n_s, mode="same") if n_s > 1 and x.size >= n_s else x


def _last(mask: np.ndarray) -> int | None:
    if mask.size == 0:
        return None
    k = int(np.argmax(mask[::-1]))
    return mask.size - 1 - k if mask[mask.size - 1 - k] else None


def apply_from_hub(t, v, w, start: int, j: int, n_s: int, opt: EventOptions) -> int | None:
    """Without a brake channel: the apply is the last row before the lock ``j`` where the hub still
    rolled freely with the drum, its speed (averaged over ``apply_smooth_s``: a toothed wheel reads
    in steps of a tooth per sample) within ``free_roll_tolerance`` of the drum's over the rolling
    radius (the median hub / drum ratio while rolling, before the event), or at the plateau of a
    hub sensor clipped at its range while rolling. None where the log holds no free rolling."""
    lo = max(start, 0)
    if j - lo < 3:
        return None
    dt = max(float(np.median(np.diff(t[lo:j]))), 1e-9)
    n_a = max(n_s, int(round(opt.apply_smooth_s / dt)))
    ws = smoothed(w, lo, j, n_a)
    vv = np.nan_to_num(v[lo:j])
    wf = np.nan_to_num(w[lo:j])
    top = float(np.max(wf)) if wf.size else 0.0
    clipped = np.abs(wf - top) <= 1e-9 * max(top, 1.0)
    clipped &= clipped.sum() >= 20  # a plateau, not one sample at the maximum
    rolling = (vv > max(1.0, opt.moving_drum_mps)) & (ws > 0) & ~clipped
    if rolling.sum() < 10:
        return None
    ratio = ws[rolling] / vv[rolling]
    # 1 / the rolling radius: the hub rolls freely at the highest ratio it shows (a braked hub turns
    # slower); the median of the top band, robust to noise and to a log whose free rolling the
    # sensor clipped (then the band is the braking's first instants: the apply found a little late)
    k = float(np.median(ratio[ratio >= 0.9 * np.quantile(ratio, 0.98)]))
    free = (np.abs(ws - k * vv) <= opt.free_roll_tolerance * k * np.maximum(vv, 1e-9)) | clipped
    free &= vv > opt.moving_drum_mps
    # free rolling lasts: a hub swinging on its suspension after the lock passes through the
    # drum's speed for an instant, it does not stay there (the last run of min_free_s or longer)
    n_min = max(2, int(round(opt.min_free_s / dt)))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], free.astype(np.int8), [0]])))
    runs = [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= n_min]
    return lo + int(runs[-1][1]) - 1 if runs else None


def rest_after(w, lo: int, j: int, end: int, n_max: int, n_smooth: int, opt: EventOptions) -> int:
    """The hub at rest (module doc) from the apply ``lo``: the approach starts where the hub's
    trailing mean falls below approach_fraction x its speed at the apply (no later than the
    confirmed lock ``j``) and ends as ``_rest`` finds; sought again after each rebound."""
    idx = np.flatnonzero(np.isfinite(w[lo:end]))
    if idx.size < 3:
        return lo
    xs = w[lo:end][idx]
    # a coarse sensor (a toothed wheel of a few dozen teeth: a tooth per sample is tens of rad/s)
    # reads 0 in most samples while the hub still turns at a few rad/s: its mean over enough samples
    # to resolve lock_speed_radps is what says the hub is at rest (the band then that mean's quantum)
    quantum = _quantum(xs)
    n_q = int(np.ceil(quantum / opt.lock_speed_radps)) if quantum > 0 else 1
    coarse = n_q > n_smooth
    if coarse:
        n_smooth = max(n_smooth, min(n_q, max(1, n_max // 4)))
    xm = _trailing_mean(xs, n_smooth)
    # the hub's speed at the apply (a coarse sensor's: the mean of its first n_smooth readings, whose
    # trailing mean is not trusted before it holds that many)
    w0 = float(np.mean(np.abs(xs[:max(8, n_smooth)]))) if coarse else float(np.median(np.abs(xs[:8])))
    last_start = int(np.searchsorted(idx, j - lo, side="right"))
    if coarse:  # the long mean lags the lock by up to its length
        last_start = min(xs.size - 1, last_start + 3 * n_smooth)
    start, rest = (min(n_smooth, max(last_start, 0)) if coarse else 0), 0
    for _ in range(5):
        below = np.abs(xm[start:last_start + 1]) < max(opt.approach_fraction * w0, opt.lock_speed_radps)
        if not below.any():
            break
        s0 = start + int(np.argmax(below))
        rest = s0 + _rest(xs[s0:s0 + n_max], xm[s0:s0 + n_max], n_smooth, opt, coarse=coarse)
        up = _rebound(xs[rest:rest + n_max], xm[rest:rest + n_max], opt.rebound_fraction * w0)
        if w0 <= 0 or up is None:
            break
        start = rest + up
        last_start = max(last_start, start)
    return lo + int(idx[rest])


def _rebound(xs: np.ndarray, xm: np.ndarray, level: float) -> int | None:
    """Where the hub swings back above ``level`` after its approach *without* swinging back below
    zero by a third as much within three rise times: the brake slipped (a rebound), rather than
    the suspension's kick, which swings about zero. None: no rebound."""
    above = np.flatnonzero(xm > level)
    if not above.size:
        return None
    i_up = int(above[0])
    i_peak = i_up + int(np.argmax(xs[i_up: i_up + 4 * max(i_up, 2)]))
    after = xs[i_peak: i_peak + 3 * max(i_peak, 5)]
    return None if after.size and after.min() < -xs[i_peak] / 3 else i_up


def _rest(xs: np.ndarray, xm: np.ndarray, n_lag: int, opt: EventOptions, *, coarse: bool = False) -> int:
    """Index into the approach's samples ``xs`` (``xm`` their trailing mean: a toothed wheel
    flickers between 0 and a tooth) where it ends, in two passes: the band from the whole window
    (the swing after the release in it: too wide, the end found a little late), then from the
    approach that found alone (its own noise and quantum: the end where it is). A coarse sensor
    (``coarse``): on the mean alone, its band the mean's own quantum (a tooth per sample over the
    ``n_lag`` samples it averages)."""
    if xs.size < 3:
        return 0
    if coarse:
        q = _quantum(xs)
        # the release's kick turns the hub back by a tooth (a braked hub only ever turns forward): the
        # first backward reading; else the mean's end of approach
        back = np.flatnonzero(xs < -0.5 * q) if opt.release_kick else np.zeros(0, int)
        if back.size:
            return max(0, int(back[0]) - 1)
        band = max(opt.rest_band_fraction * opt.lock_speed_radps, opt.rest_quantum_factor * q / n_lag)
        k = _approach_end(xm, band, kick=opt.release_kick)
        return k or 0
    band = _band(xs, opt)
    k = _approach_end(xm, band, kick=opt.release_kick)
    if k is not None and k >= 8:
        band = _band(xs[: k + 1], opt)
        k = _approach_end(xm, band, kick=opt.release_kick) or k
    if not k:
        return 0
    # the mean lags the samples: the kick itself is the first raw sample off the approach in the
    # mean's window before (a flicker there moves it a few samples early at most)
    lo = max(0, k - n_lag)
    raw = _approach_end(xs[lo:k + 2], band, kick=opt.release_kick)
    return lo + raw if raw is not None else k


def _approach_end(xs: np.ndarray, band: float, *, kick: bool = True) -> int | None:
    """Index into ``xs`` (the hub's finite samples from the approach on) where the approach ends:
    the last sample before the hub leaves it (rises above its running minimum, or below zero, by
    the band: released onto the suspension, the sidewall's torque kicks it), else the first
    sample within the band of zero (a hub held at rest without a kick: a rigid suspension), else
    None. The kick comes first because it marks the release itself: a slow approach creeps
    within a noise band of zero long before it (and a toothed-wheel hub reads 0 all along it)."""
    run_min = np.minimum.accumulate(xs)
    left = (xs > run_min + band) | (xs < -band)
    at_rest = np.abs(xs) <= band
    if not kick and at_rest.any():  # a rigid suspension: the hub, at rest, is not kicked
        return int(np.argmax(at_rest))
    if left.any():
        return max(0, int(np.argmax(left)) - 1)
    return int(np.argmax(at_rest)) if at_rest.any() else None



def _band(xs: np.ndarray, opt: EventOptions) -> float:
    """How far the hub may stray on its approach without leaving it: its noise (second
    differences) and its quantum (the typical step between readings: a toothed wheel's is a
    tooth per sample), over ``xs``, and the floor."""
    from .lock_state import noise_rms

    noise = noise_rms(xs) if xs.size >= 8 else float("nan")
    quantum = _quantum(xs)
    return max(opt.rest_band_fraction * opt.lock_speed_radps,
               opt.rest_noise_factor * noise if np.isfinite(noise) else 0.0, opt.rest_quantum_factor * quantum)



def _quantum(xs: np.ndarray) -> float:
    """The typical step between readings (a toothed wheel's: a tooth per sample); 0 if none."""
    steps = np.abs(np.diff(xs))
    steps = steps[steps > 0]
    return float(np.median(steps)) if steps.size else 0.0


def _trailing_mean(x: np.ndarray, n: int) -> np.ndarray:
    """The mean of each sample and the n - 1 before it (fewer at the start): causal, so a kick is
    seen no earlier than it happens."""
    if n <= 1:
        return x
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(1, x.size + 1)
    lo = np.maximum(i - n, 0)
    return (c[i] - c[lo]) / (i - lo)
