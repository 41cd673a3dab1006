"""Role series onto one timeline: cleaning (sort, repeats, implausible values), gap finding, and
linear interpolation that leaves gaps empty — the alignment step of ``recording``."""
from __future__ import annotations


import numba as nb
import numpy as np

from ..models.jit_cache import announce_compiling
from .channels import ROLES
from .notes import note
from .errors import TimestampWarning

announce_compiling()

GAP_FACTOR = 3.0  # a step longer than this many median sample periods is a gap

# Implausible timestamps, one rule for every format (CAN frames of any reader, MCAP messages):
# a time that is not finite; a run of times a day or more away from the log's main run (a jump by
# years, a wrapped or overflowed clock); a small run (under 1 % of the stamps) sitting, in the
# file's order, inside the main run's stretch yet more than a minute away from it in time; a short
# stretch (in the file's order) that steps more than a second away and back (a clock glitch). A
# pause of the log followed by more data is none of these.
RUN_GAP_S = 60.0  # sorted times further apart than this start a new run
FAR_S = 86400.0  # a run this far from the main one is not the log's time
SMALL_RUN_SHARE = 0.01
STEP_S = 1.0  # a stretch stepping this far out of the log's time and back is a glitch


@nb.njit(cache=True)
def _all_clean(t, v, lo, hi):
    """True when the series needs no cleaning: times increasing and finite, values present and
    within lo..hi (one pass; the common case of a healthy log)."""
    for i in range(t.size):
        if not np.isfinite(t[i]) or np.isnan(v[i]) or not (lo <= v[i] <= hi):
            return False
        if i and not t[i] > t[i - 1]:
            return False
    return True


@nb.njit(cache=True, nogil=True)
def _plain(t, span, step):
    """One pass: every time finite and every step from one time to the next at least ``-step``
    and at most ``span``. Then nothing is implausible: the sorted times have no hole wider than
    ``span`` (one run: no far or small one), and no step wider than ``step`` goes back (no
    excursion out and back). A log of any length passes; a batch of times is checked in one pass."""
    for i in range(t.size):
        x = t[i]
        if not np.isfinite(x) or (i and not (t[i - 1] - step <= x <= t[i - 1] + span)):
            return False
    return True


def implausible_times(t: np.ndarray) -> np.ndarray | None:
    """Which of ``t`` (seconds, in the file's order) are not plausible times of the log (see the
    rule above); None when every one is (the common case: one compiled pass, nothing allocated)."""
    t = np.ascontiguousarray(t, np.float64)
    if t.size == 0 or _plain(t, RUN_GAP_S, STEP_S):
        return None
    compact = bool(np.isfinite(t).all() and float(t.max()) - float(t.min()) <= RUN_GAP_S)
    bad = ~np.isfinite(t)
    if not compact:
        _far_runs(t, bad)
    _excursions(t, bad)
    return bad if bad.any() else None


def _far_runs(t: np.ndarray, bad: np.ndarray) -> None:
    """Mark (in ``bad``) the runs of sorted times far from the main run, or small and inside it."""
    where = np.flatnonzero(~bad)
    if not where.size:
        return
    order = np.argsort(t[where], kind="stable")
    ts = t[where][order]
    bounds = np.concatenate([[0], np.flatnonzero(np.diff(ts) > RUN_GAP_S) + 1, [ts.size]])
    sizes = np.diff(bounds)
    main = int(np.argmax(sizes))
    pos = where[order]  # file positions of the sorted times
    first, last = np.minimum.reduceat(pos, bounds[:-1]), np.maximum.reduceat(pos, bounds[:-1])
    start, stop = ts[bounds[:-1]], ts[bounds[1:] - 1]
    far = (start - stop[main] > FAR_S) | (start[main] - stop > FAR_S)
    inside = (first > first[main]) & (last < last[main]) & (sizes < SMALL_RUN_SHARE * ts.size)
    out = far | inside
    out[main] = False
    for k in np.flatnonzero(out):
        bad[pos[bounds[k]:bounds[k + 1]]] = True


def _excursions(t: np.ndarray, bad: np.ndarray) -> None:
    """Mark the short stretches (in the file's order) that step more than ``STEP_S`` away and then
    back to about where they left: a clock glitch, not the log's time."""
    where = np.flatnonzero(~bad)
    tg = t[where]
    d = np.diff(tg)
    steps = np.flatnonzero(np.abs(d) > STEP_S)
    longest = max(1, int(SMALL_RUN_SHARE * tg.size))
    skip_to = -1
    for a, b in zip(steps[:-1].tolist(), steps[1:].tolist(), strict=True):
        if a <= skip_to:
            continue
        if (d[a] > 0) != (d[b] > 0) and b - a <= longest and abs(tg[b + 1] - tg[a]) < 0.5 * abs(d[a]):
            bad[where[a + 1:b + 1]] = True
            skip_to = b


def drop_implausible(frame, what: str, path):
    """A polars frame of messages (``t_s``, in the file's order) without those of implausible
    times (``implausible_times``), counted in a note that says where the first was (MCAP topics)."""
    import polars as pl

    from .can_frames import log_time_text

    t = frame["t_s"].cast(pl.Float64).to_numpy()
    bad = implausible_times(t)
    if bad is None:
        return frame
    i = int(np.argmax(bad))
    before, good = t[:i][~bad[:i]], t[~bad]
    where = f", after {log_time_text(float(before[-1]), float(good.min()))}" if before.size else ""
    note(f"{path}: {int(bad.sum())} message(s) on {what} with implausible log times dropped (not finite, a day or "
         f"more away from the log, or a stretch stepping out of it and back): the first is message {i + 1}{where}",
         TimestampWarning, stacklevel=3)
    return frame.filter(pl.Series(~bad))


def clean(t: np.ndarray, v: np.ndarray, role: str, path) -> tuple[np.ndarray, np.ndarray]:
    """A role's samples sorted by time, repeats and NaN (absent) dropped, values outside the
    role's plausible range left out — each with a warning that counts them."""
    lo, hi = ROLES[role].plausible if role in ROLES else (-np.inf, np.inf)
    if t.dtype == np.float64 and v.dtype == np.float64 and _all_clean(t, v, float(lo), float(hi)):
        return t, v  # nothing to clean (and nothing copied)
    back = int(np.sum(t[1:] < t[:-1]))
    if back:
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
    dup = np.zeros(t.size, bool)
    dup[1:] = t[1:] == t[:-1]
    if back or dup.any():
        note(f"{path}: {role}: {back} timestamps went backwards, {int(dup.sum())} repeated; "
                      f"sorted and kept the first of each repeat", TimestampWarning, stacklevel=3)
    keep = ~dup & np.isfinite(t) & ~np.isnan(v)  # NaN = absent (e.g. another multiplexer value)
    odd = keep & ~((v >= lo) & (v <= hi))  # inf, 1e300, a saturated or garbage signal
    if odd.any():
        note(f"{path}: {role}: {int(odd.sum())} of {int(keep.sum())} values outside the plausible "
                      f"{lo:g}..{hi:g} (e.g. {v[odd][0]:g}) left empty", UserWarning, stacklevel=3)
        keep &= ~odd
    if keep.all():
        return t, v
    return t[keep], v[keep]


@nb.njit(cache=True, nogil=True)  # (``recording._layout`` finds the steps of several series in threads)
def _steps(t, period, gap_factor, gap_idx):
    """One pass over sorted times: the indices a gap (a step > gap_factor periods) follows, into
    ``gap_idx``, their count, and the steps of 1.5..gap_factor periods (a lost sample)."""
    n_gap = 0
    n_drop = 0
    for i in range(t.size - 1):
        dt = t[i + 1] - t[i]
        if dt > gap_factor * period:
            gap_idx[n_gap] = i
            n_gap += 1
        elif dt > 1.5 * period:
            n_drop += 1
    return n_gap, n_drop


def steps(t: np.ndarray) -> tuple[np.ndarray, float, int]:
    """(indices i where t[i] -> t[i+1] is a gap, the median sample period, the lost single
    samples: steps of 1.5..GAP_FACTOR periods) of a sorted series; one array of steps made."""
    if t.size < 3:
        return np.zeros(0, np.int64), np.inf, 0
    dt = np.diff(t)
    k = dt.size // 2
    dt.partition([k - 1, k] if dt.size % 2 == 0 else k)  # in place: the steps are not needed in order
    period = float(0.5 * (dt[k - 1] + dt[k])) if dt.size % 2 == 0 else float(dt[k])  # np.median's value
    del dt
    gap_idx = np.empty(t.size, np.int64)
    n_gap, n_drop = _steps(t, period, GAP_FACTOR, gap_idx)
    return gap_idx[:n_gap].copy(), period, int(n_drop)


def steps_of(times: dict) -> dict:
    """``steps`` of each array of ``times`` (key -> sorted times), the long ones on two threads
    (numpy's partition and the compiled pass release the GIL: a 10 M-frame log's times in about
    half the time)."""
    if len(times) < 2 or sum(t.size for t in times.values()) < 1 << 20:
        return {k: steps(t) for k, t in times.items()}
    from concurrent.futures import ThreadPoolExecutor

    order = sorted(times, key=lambda k: -times[k].size)  # the longest first: the two threads end together
    with ThreadPoolExecutor(2) as pool:
        return dict(zip(order, pool.map(steps, [times[k] for k in order]), strict=True))


@nb.njit(cache=True)
def _interp_gapped(t_base, t, v, gap_after, out):
    """np.interp(t_base, t, v, left=nan, right=nan), NaN where the enclosing step of t is a gap;
    one merge pass (both sorted)."""
    n = t.size
    j = 0
    for i in range(t_base.size):
        x = t_base[i]
        if n == 0 or not (t[0] <= x <= t[n - 1]):
            out[i] = np.nan
            continue
        while j + 1 < n and t[j + 1] <= x:
            j += 1
        if x == t[j]:
            out[i] = v[j]
        elif gap_after[j]:
            out[i] = np.nan
        else:  # numpy's formula, so the values are np.interp's
            slope = (v[j + 1] - v[j]) / (t[j + 1] - t[j])
            out[i] = slope * (x - t[j]) + v[j]


def align(t_base: np.ndarray, t: np.ndarray, v: np.ndarray, gap_idx: np.ndarray) -> np.ndarray:
    """v at t_base (sorted): linear between neighbouring samples, NaN across the gaps (after
    samples ``gap_idx``, from ``gaps``) and outside the range."""
    gap_after = np.zeros(t.size, np.bool_)
    gap_after[gap_idx] = True
    out = np.empty(t_base.size, np.float64)
    _interp_gapped(np.ascontiguousarray(t_base, np.float64), np.ascontiguousarray(t, np.float64),
                   np.ascontiguousarray(v, np.float64), gap_after, out)
    return out
