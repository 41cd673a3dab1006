"""Sample times of a periodic channel whose stamps are arrival times (a live bus on a loaded machine,
or a recording of one): a DAQ sends each channel at a fixed rate, but a busy receiver stamps frames
in bunches (many within a fraction of the period, then a hole of tens of periods). The growth rate
is a slope in time, so bunched stamps bend it; the sample times are rebuilt from the rate.

Assumptions, stated where they are used: the channel is periodic (one period, a stable clock:
one straight line of times against sample number over the log); a frame is stamped no earlier
than it was sent (arrival = send + a delay >= 0), so the sample numbers follow from the lower
envelope of the stamps; a frame lost is a sample number skipped for good, where a bunch only
delays its frames. Stamps whose steps are regular (``is_regular``) are left as they are.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Jitter:
    """What the stamps of one channel look like, and whether they were rebuilt."""
    period_s: float
    bunched_share: float  # steps under a tenth of the period
    spread_s: float  # the steps' robust spread about the period (1.4826 MAD)
    largest_step_s: float
    rebuilt: bool
    dropped: int = 0  # sample numbers the rebuild skipped (lost frames)
    counter: bool = False  # the sample numbers came from the message's frame counter (decoders/counters.py)

    def describe(self) -> str:
        """The stamps' look in one line: the bunched share, the spread and the largest hole, in ms."""
        return (f"{100 * self.bunched_share:.0f} % of the steps under a tenth of the {1e3 * self.period_s:.3g} ms period, "
                f"spread {1e3 * self.spread_s:.3g} ms, holes up to {1e3 * self.largest_step_s:.3g} ms")


@dataclass(frozen=True)
class JitterOptions:
    """The thresholds ``inspect`` and the rebuild judge a channel's stamps by (shares of the period,
    counts of samples, ``gap_s`` in s)."""
    max_bunched_share: float = 0.05  # more steps than this under period / 10: stamped on arrival, bunched
    max_spread: float = 0.15  # steps spread (1.4826 MAD) wider than this share of the period: on arrival, or aperiodic
    # (a DAQ's own jitter: 35 us on a 0.5 ms period, 7 %, in the independent generator; a loaded receiver: 20 %)
    block_samples: int = 100  # the envelope's blocks (each must hold one frame sent and stamped without delay)
    # a period explains the stamps when their envelope locks onto it beyond chance: n R^2 >= lock_z
    # (Rayleigh's test over the n blocks, R the mean resultant length; random phases: P = exp(-lock_z))
    lock_z: float = 12.0
    envelope_samples: int = 400  # the lower envelope of the stamps over this many samples (a bunch is shorter)
    gap_s: float = 0.25  # a step this long is a pause in the data (each side rebuilt apart), not a receiver's hole


def _period(d: np.ndarray) -> float:
    """The channel's period from its steps ``d`` (the gaps of a pause taken out): their mean, refined
    to the median of the steps near it (lost frames lengthen the mean; bunching leaves only the mean)."""
    p0 = float(np.mean(d)) if d.size else float("nan")
    near = d[(d > 0.5 * p0) & (d < 1.5 * p0)]
    return float(np.median(near)) if near.size >= 0.5 * d.size else p0


def inspect(t: np.ndarray, opt: JitterOptions | None = None) -> Jitter:
    """What the stamps ``t`` (s) of one channel look like: their period, bunched share, spread and
    largest step (steps of a pause left out); the period NaN with fewer than 8 steps."""
    opt = opt or JitterOptions()
    d = np.diff(t)
    d = d[d < opt.gap_s]  # a pause (a gap, the space between a long log's spans) is not a step
    if d.size < 8:
        return Jitter(float("nan"), 0.0, 0.0, 0.0, False)
    p = _period(d)
    spread = float(1.4826 * np.median(np.abs(d - p)))
    return Jitter(p, float(np.mean(d < 0.1 * p)), spread, float(d.max()), False)


def is_regular(j: Jitter, opt: JitterOptions = JitterOptions()) -> bool:
    """Stamps that are sample times: few steps bunched under a tenth of the period and a narrow
    spread. (Stamps that are neither are rebuilt only where they prove periodic: ``periodic_times``;
    an aperiodic channel, one sent on change, has a wide spread too.)"""
    return j.bunched_share <= opt.max_bunched_share and j.spread_s <= opt.max_spread * j.period_s


def _running_min_ahead(x: np.ndarray, n: int) -> np.ndarray:
    """min(x[i:i+n]) for every i (scipy's sliding minimum, its window moved to start at i)."""
    from scipy.ndimage import minimum_filter1d

    n = max(1, min(n, x.size))
    return minimum_filter1d(x, size=n, mode="nearest", origin=-(n // 2))


def periodic_times(t: np.ndarray, opt: JitterOptions = JitterOptions(), *,
                   counter: np.ndarray | None = None) -> tuple[np.ndarray, Jitter]:
    """(the sample times, what the stamps looked like): ``t`` itself where its steps are regular, or
    where a period does not explain them (an aperiodic channel); else times on the channel's
    period, t0 + P k, with k the sample numbers: the message's own frame counter's
    (decoders/counters.py) where it has one, else counted from the stamps (frames lost included)."""
    if t.size < 32:
        return t, Jitter(float("nan"), 0.0, 0.0, 0.0, False)
    j = inspect(t, opt)
    if not np.isfinite(j.period_s) or is_regular(j, opt):
        return t, j
    counted = counter is not None and counter.size == t.size
    cuts = np.flatnonzero(np.diff(t) >= opt.gap_s) + 1  # each stretch between pauses on its own line
    ks = np.split(counter, cuts) if counted else [None] * (cuts.size + 1)
    parts = [(seg, 0, True) if seg.size < 32 else _on_counter(seg, k - k[0]) if k is not None
             else _rebuilt(seg, j.period_s, opt) for seg, k in zip(np.split(t, cuts), ks, strict=True)]
    if not all(ok for _, _, ok in parts):
        return t, j  # no period explains the stamps: sent on change, or on more than one clock
    out = np.concatenate([x for x, _, _ in parts])
    return out, dataclasses.replace(j, period_s=float(np.median(np.diff(out))), rebuilt=True,
                                    dropped=sum(n for _, n, _ in parts), counter=counted)


def _on_counter(t: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, int, bool]:
    """One stretch's times t0 + P k for the counter's sample numbers k (as ``_rebuilt`` returns
    them): P from a line through the stamps against k (the delays, bunched or not, average out),
    shifted under them (their 2 % quantile)."""
    slope, icpt = np.polyfit(k, t, 1)
    icpt += float(np.quantile(t - (icpt + slope * k), 0.02))
    return icpt + slope * k, int(k[-1] - k.size + 1), True


def _envelope(t: np.ndarray, p: float, w: int) -> np.ndarray:
    """The stamps' lower envelope against t[0] + p i, in periods: the earliest arrival of each block
    of ``w`` samples (assumption: each block holds a frame that arrived without delay)."""
    n = t.size // w
    return ((t[:n * w] - t[0]) - np.arange(n * w) * p).reshape(n, w).min(axis=1) / p


def _lock_in(t: np.ndarray, p: float, w: int) -> tuple[float, float]:
    """(how well the period p explains the stamps, R in 0..1, and the envelope's offset in periods): the
    envelope is t0 + p (lost frames) + a small delay - whole periods - only at the right period, so
    the mean resultant length of exp(2 pi i envelope) is ~1 there and falls off elsewhere (a wrong
    period drifts the envelope through fractions of a period; lost frames leave it alone)."""
    z = np.mean(np.exp(2j * np.pi * _envelope(t, p, w)))
    return float(abs(z)), float(np.angle(z) / (2 * np.pi))


def _period_locked(t: np.ndarray, p0: float, w: int) -> float:
    """The period that locks the envelope onto whole periods: a coarse search about p0 on the first
    samples (within +-1/(2w): beyond, a block of w samples gains a whole period and locks again),
    refined on all of them."""
    head = t[: 200 * w]
    best = p0
    for rel, steps, part in ((0.45 / w, 451, head), (2e-5, 81, t), (5e-7, 81, t), (1.25e-8, 81, t)):
        grid = best * (1 + np.linspace(-rel, rel, steps))
        best = float(grid[np.argmax([_lock_in(part, q, w)[0] for q in grid])])
    return best


def _rebuilt(t: np.ndarray, period_s: float, opt: JitterOptions) -> tuple[np.ndarray, int, bool]:
    """One stretch without pauses: (its sample times, the frames counted lost, whether a period
    explains its stamps). The period is the one that puts the stamps' lower envelope on whole
    periods (``_period_locked``); a frame lost then lifts the deficit of samples against the time
    elapsed by one for good, a bunch's delay only for a while: the lowest deficit over the next
    samples, rounded, is the frames lost so far."""
    w = int(np.clip(t.size // 40, 8, opt.block_samples))  # 40 blocks at least: the lock test needs them
    p = _period_locked(t, period_s, w)
    locked, _ = _lock_in(t, p, w)
    if (t.size // w) * locked ** 2 < opt.lock_z:
        return t, 0, False
    i = np.arange(t.size, dtype=np.float64)
    deficit = (t - t[0]) / p - i
    low = _running_min_ahead(deficit, opt.envelope_samples)  # frames lost so far + the least delay
    # (the last samples have no calm frame after them to show a delay for what it is: a bunch there
    # counts as frames lost, and the times of those few samples come out late)
    offset = float(np.angle(np.mean(np.exp(2j * np.pi * low))) / (2 * np.pi))
    lost = np.maximum.accumulate(np.maximum(np.round(low - offset), 0.0))
    line = t[0] + p * (i + lost)
    line += float(np.quantile(t - line, 0.02))  # arrival = send + a delay >= 0: the line under the stamps
    return line, int(lost[-1]), True


def sample_times(done: dict, t: np.ndarray, where: str, counter: np.ndarray | None = None) -> tuple[np.ndarray, Jitter]:
    """``periodic_times`` of ``t`` once per array (roles of one message share theirs: ``done`` keeps
    what was rebuilt, by id), saying so in a TimestampWarning where it was rebuilt."""
    if id(t) not in done:
        done[id(t)] = periodic_times(t, counter=counter)
        j = done[id(t)][1]
        if j.rebuilt:
            from .align import TimestampWarning
            from .notes import note

            how = " and its frame counter" if j.counter else ""
            note(f"{where}: its timestamps are arrival times, not sample times ({j.describe()}): rebuilt from "
                 f"its {1 / j.period_s:.4g} Hz rate{how}", TimestampWarning, stacklevel=4)
    return done[id(t)]
