"""A speed sensor's own dynamics: a latency and a first-order low-pass (a rig's ring-speed
sensor often has both: a few ms, a corner at 40-80 Hz). The model alongside predicts what the
sensor shows, so its prediction goes through the sensor's response; the response is fitted
with the state at lock (lock_state.py) and in the torsion fit, as nuisance parameters
(``FREE``: bounded, pulled weakly to none).

Assumption: the response is the same over the event (a linear, time-invariant sensor).
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ...models.jit_cache import announce_compiling

announce_compiling()

# the fitted parameters: (name, lower bound, upper bound) in ms
FREE = (("delay_ms", 0.0, 20.0), ("lag_ms", 0.0, 8.0))


def bounds(channels) -> tuple[list[float], list[float]]:
    """The sensor parameters' bounds for a fit of these channels: free only beside a reference
    that does not go through the ring's sensor (hub speed, twist); with the ring alone a latency
    is a phase the initial state absorbs, so it is held at none (an upper bound of ~0)."""
    reference = any(c != "ring_speed_radps" for c in channels)
    return [lo for _, lo, _ in FREE], [hi if reference else 1e-9 for _, _, hi in FREE]


@dataclass(frozen=True)
class SensorResponse:
    """A speed sensor's latency and first-order low-pass (module doc); the default is none."""
    delay_s: float = 0.0  # latency
    lag_s: float = 0.0  # first-order low-pass time constant (corner 1 / (2 pi lag))

    @classmethod
    def of(cls, values_ms) -> "SensorResponse":
        """The response from ``values_ms``: (delay, lag) in ms, in ``FREE``'s order."""
        return cls(float(values_ms[0]) * 1e-3, float(values_ms[1]) * 1e-3)

    @property
    def is_none(self) -> bool:
        """Neither a latency nor a low-pass: ``apply`` and ``undo`` return the signal as it is."""
        return self.delay_s <= 0 and self.lag_s <= 0

    def undo(self, t_s: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The signal before the sensor, from what it showed: advanced by the latency, the
        low-pass inverted (``apply``'s inverse; the value after the last sample held)."""
        if self.is_none or y.size < 3:
            return y
        return _undone(t_s, y, self)

    def apply(self, t_s: np.ndarray, x: np.ndarray) -> np.ndarray:
        """What the sensor shows of ``x`` (sampled at ``t_s``, increasing): delayed (the value
        before the first sample held) and low-passed (exactly, for the samples' spacing; the
        filter starts settled at the first value)."""
        if self.is_none or x.size < 2:
            return x
        ok = np.isfinite(x)
        if not ok.any():
            return x
        y = np.interp(t_s - self.delay_s, t_s[ok], x[ok]) if self.delay_s > 0 else np.where(ok, x, np.nan)
        if self.lag_s > 0:
            y = _first_order(t_s, np.nan_to_num(y, nan=float(x[ok][0])), self.lag_s)
        return np.where(np.isfinite(x), y, np.nan)


def _undone(t_s: np.ndarray, y: np.ndarray, r: "SensorResponse") -> np.ndarray:
    ok = np.isfinite(y)
    x = np.interp(t_s + r.delay_s, t_s[ok], y[ok]) if r.delay_s > 0 else np.where(ok, y, np.nan)
    if r.lag_s > 0:  # x = y + lag y' inverts the first-order low-pass (the derivative amplifies the noise by lag/dt)
        x = x + r.lag_s * np.gradient(x, t_s)
    return np.where(ok, x, np.nan)


def _first_order(t_s: np.ndarray, x: np.ndarray, lag_s: float) -> np.ndarray:
    """y' = (x - y) / lag, exactly for an input linear between its samples (first-order hold)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    h = np.diff(np.asarray(t_s, dtype=np.float64))
    e = np.exp(-h / lag_s)
    slope = np.divide(np.diff(x), h, out=np.zeros(h.size), where=h > 0)
    return _first_order_hold(x, e, slope, float(lag_s))


@nb.njit(cache=True)
def _first_order_hold(x, e, slope, lag_s):
    """``_first_order``'s recursion, compiled: a fit applies the sensor to its prediction at every
    evaluation (~270 times for one event's state at lock), where a Python loop over the samples
    took a tenth of the fit's time. The same IEEE operations in the same order (no fast-math)."""
    out = np.empty_like(x)
    if x.size == 0:
        return out
    y = out[0] = x[0]
    for i in range(e.size):
        y = x[i + 1] - slope[i] * lag_s + (y - x[i] + slope[i] * lag_s) * e[i]
        out[i + 1] = y
    return out
