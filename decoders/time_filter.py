"""Reading only stretches of a log (``decoders/spans.py``): which frames fall in them, and the
whole log's sample steps counted as the frames stream past (what ``align.steps`` would say of
the whole log's times, without holding them)."""
from __future__ import annotations

import numpy as np

from .align import GAP_FACTOR

HOLD_STEPS = 4096  # the period is the median of the first this many steps (all of them in a shorter log)


def inside(t_s: np.ndarray, bounds_s: np.ndarray) -> np.ndarray:
    """Which of ``t_s`` lie in one of the spans ``bounds_s`` (flat, sorted: from0, to0, from1, ...;
    each span [from, to)): one ``searchsorted`` on the bounds."""
    return (np.searchsorted(bounds_s, t_s, side="right") % 2) == 1


class StepTally:
    """One message's times as they stream past, batch after batch: the first and last time, the
    steps of 1.5..GAP_FACTOR sample periods (a lost sample) and the gaps (longer steps, as (from,
    to) rows), the period being the median of its first 4096 steps or more (the
    whole log's median in a log of one rate: the counts are then ``align.steps``')."""

    def __init__(self):
        self.first_s = self.last_s = float("nan")
        self.period_s = float("nan")
        self.dropped = 0
        self.gaps: list[tuple[float, float]] = []
        self._held: list[np.ndarray] = []  # the times before the period is known (a few batches at most)

    def add(self, t_s: np.ndarray) -> None:
        """Counts the steps of the next batch of times ``t_s`` (s, in log order); the first batches are
        held until ``HOLD_STEPS`` steps give the period."""
        if not t_s.size:
            return
        if np.isnan(self.first_s):
            self.first_s = float(t_s[0])
        if np.isnan(self.period_s):
            self._held.append(t_s)
            held = np.concatenate(self._held)
            if held.size <= HOLD_STEPS:
                return
            self._held = []
            self.period_s = float(np.median(np.diff(held)))
            self._count(held)
            return
        self._count(np.concatenate([[self.last_s], t_s]))

    def _count(self, t: np.ndarray) -> None:
        dt = np.diff(t)
        big = np.flatnonzero(dt > GAP_FACTOR * self.period_s)
        self.gaps.extend(zip(t[big].tolist(), t[big + 1].tolist(), strict=True))
        self.dropped += int(np.count_nonzero((dt > 1.5 * self.period_s) & ~(dt > GAP_FACTOR * self.period_s)))
        self.last_s = float(t[-1])

    def close(self) -> StepTally:
        """The tally, finished: a message of HOLD_STEPS frames or fewer has its period from all of them."""
        if self._held:
            held = np.concatenate(self._held)
            self._held = []
            self.period_s = float(np.median(np.diff(held))) if held.size > 1 else float("inf")
            self._count(held)
        return self
