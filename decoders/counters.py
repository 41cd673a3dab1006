"""A message's own frame counter (a DBC signal such as ``RingCnt``, ``WheelCounter``, ``AliveCounter``
that the DAQ steps by one per frame and wraps): where arrival stamps are rebuilt
(decoders/timebase.py) it gives the sample numbers outright - frames lost are its skips, whatever
the stamps' bunching hides.

Assumptions: a counter is an unsigned integer signal of the same message whose name says so
(``COUNTER_NAME``) and that steps by exactly one (mod its range) between most frames
(``MIN_STEP_ONE_SHARE``): an encoder's tooth count or a test counter does not, and is not used.
"""
from __future__ import annotations

import re

import numpy as np

COUNTER_NAME = re.compile(r"(counter|cnt|alive|seq)", re.IGNORECASE)
MIN_STEP_ONE_SHARE = 0.9  # of the steps (mod the range) exactly one: a frame counter, one skip per frame lost


def frame_counter(table: dict[str, np.ndarray] | None, ranges: dict[str, tuple[float, float, float]],
                  t: np.ndarray) -> np.ndarray | None:
    """The sample numbers (0, 1, 2 ... with a skip per frame lost) from the message's counter
    signal, if it has one that behaves as a frame counter and is stamped like ``t``; else None."""
    if not table or table.get("t_s") is not t:
        return None
    for name, values in table.items():
        if name == "t_s" or not COUNTER_NAME.search(name) or values.size != t.size or values.size < 8:
            continue
        lo, hi, step = ranges.get(name, (0.0, 255.0, 1.0))
        v = np.asarray(values, float)
        if step != 1 or lo != 0 or not np.all(np.isfinite(v)) or np.any(v != np.round(v)):
            continue
        steps = np.mod(np.diff(v), hi - lo + 1)
        if np.mean(steps == 1) < MIN_STEP_ONE_SHARE or np.any(steps == 0):
            continue
        return np.concatenate([[0.0], np.cumsum(steps)])
    return None
