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

    def describe(self) -> str:
        return (f"{100 * self.bunched_share:.0f} % of the steps under a tenth of the {1e3 * self.period_s:.3g} ms period, "
                f"spread {1e3 * self.spread_s:.3g} ms, holes up to {1e3 * self.largest_step_s:.3g} ms")


@dataclass(frozen=True)
class JitterOptions:
    max_bunched_share: float = 0.05  # more steps than this under period / 10: stamped on arrival, bunched
    envelope_samples: int = 400  # the lower envelope of the stamps over this many samples (a bunch is shorter)
    gap_s: float = 0.25  # a step this long is a pause in the data (each side rebuilt apart), not a receiver's hole


def _period(d: np.ndarray) -> float:
    """The channel's period from its steps ``d`` (the gaps of a pause taken out): their mean, refined
    to the median of the steps near it (lost frames lengthen the mean; bunching leaves only the mean)."""
    p0 = float(np.mean(d)) if d.size else float("nan")
    near = d[(d > 0.5 * p0) & (d < 1.5 * p0)]
    return float(np.median(near)) if near.size >= 0.5 * d.size else p0


def inspect(t: np.ndarray, opt: JitterOptions | None = None) -> Jitter:
    opt = opt or JitterOptions()
    d = np.diff(t)
    d = d[d < opt.gap_s]  # a pause (a gap, the space between a long log's spans) is not a step
    if d.size < 8:
        return Jitter(float("nan"), 0.0, 0.0, 0.0, False)
    p = _period(d)
    spread = float(1.4826 * np.median(np.abs(d - p)))
    return Jitter(p, float(np.mean(d < 0.1 * p)), spread, float(d.max()), False)


def is_regular(j: Jitter, opt: JitterOptions = JitterOptions()) -> bool:
    """Stamps that are sample times: few steps bunched under a tenth of the period. (A wide spread
    alone is not the receiver's signature: an aperiodic channel, one sent on change, has one too,
    and its times must not be put on a period.)"""
    return j.bunched_share <= opt.max_bunched_share


def _running_min_ahead(x: np.ndarray, n: int) -> np.ndarray:
    """min(x[i:i+n]) for every i (scipy's sliding minimum, its window moved to start at i)."""
    from scipy.ndimage import minimum_filter1d

    n = max(1, min(n, x.size))
    return minimum_filter1d(x, size=n, mode="nearest", origin=-(n // 2))


def periodic_times(t: np.ndarray, opt: JitterOptions = JitterOptions()) -> tuple[np.ndarray, Jitter]:
    """(the sample times, what the stamps looked like): ``t`` itself where its steps are regular;
    else times on the channel's period, t0 + P k, with k the sample numbers (frames lost counted,
    from the stamps' lower envelope) and P, t0 fitted to the stamps' lower envelope."""
    if t.size < 32:
        return t, Jitter(float("nan"), 0.0, 0.0, 0.0, False)
    j = inspect(t, opt)
    if not np.isfinite(j.period_s) or is_regular(j, opt):
        return t, j
    cuts = np.flatnonzero(np.diff(t) >= opt.gap_s) + 1
    if cuts.size:  # each stretch between pauses on its own line
        parts = [_rebuilt(seg, opt) if seg.size >= 32 else (seg, 0) for seg in np.split(t, cuts)]
        out = np.concatenate([x for x, _ in parts])
        return out, dataclasses.replace(j, rebuilt=True, dropped=sum(n for _, n in parts))
    out, lost = _rebuilt(t, opt)
    return out, dataclasses.replace(j, period_s=float(np.median(np.diff(out))), rebuilt=True, dropped=lost)


def _rebuilt(t: np.ndarray, opt: JitterOptions) -> tuple[np.ndarray, int]:
    """One stretch without pauses: (its sample times, the frames counted lost)."""
    p0 = float((t[-1] - t[0]) / (t.size - 1))
    i = np.arange(t.size, dtype=np.float64)
    # frames lost before sample i: the deficit of samples against the time elapsed, at its lowest
    # over the next samples (a bunch's delay lifts it for a while, a loss for good); never decreasing
    deficit = (t - t[0]) / p0 - i
    lost = np.maximum.accumulate(np.maximum(np.round(_running_min_ahead(deficit, opt.envelope_samples)), 0.0))
    k = i + lost
    # the line under the stamps: least squares, then shifted down to their 2 % quantile (arrival = send + delay)
    slope, icpt = np.polyfit(k, t, 1)
    icpt += float(np.quantile(t - (icpt + slope * k), 0.02))
    return icpt + slope * k, int(lost[-1])


def sample_times(done: dict, t: np.ndarray, where: str) -> tuple[np.ndarray, Jitter]:
    """``periodic_times`` of ``t`` once per array (roles of one message share theirs: ``done`` keeps
    what was rebuilt, by id), saying so in a TimestampWarning where it was rebuilt."""
    if id(t) not in done:
        done[id(t)] = periodic_times(t)
        j = done[id(t)][1]
        if j.rebuilt:
            from .align import TimestampWarning
            from .notes import note

            note(f"{where}: its timestamps are arrival times, not sample times ({j.describe()}): rebuilt from "
                 f"its {1 / j.period_s:.4g} Hz rate", TimestampWarning, stacklevel=4)
    return done[id(t)]
