"""The model's state at lock, estimated from the first cycles of the measured speeds.

A rig measures ring and hub speed (the paper's rig no sidewall twist, and nobody the
bristle deflection or the hub angle); the model alongside needs the whole state at lock.
Near the locked equilibrium ``y_eq(v_lock)`` the deviation evolves as
``x(τ) = expm(J τ) x0`` (J the frozen-speed Jacobian at the lock speed, τ = t − t_lock), and
every measured speed is a row of that: ``ω_ring(τ) = [expm(J τ)]_{ω_r,:} x0 + bias``. So x0
is a linear least-squares problem over the first ``window_s`` after lock:

- the channels used are whatever the frame has (ring speed; hub speed on a compliant rig;
  the twist, ring minus hub angle, when mapped), each weighted by its own noise level (the
  scatter of its second differences, so a 10x noisier channel weighs 100x less);
- every channel gets a constant offset (speed sensors' bias; the twist sensor's zero);
- states the data do not constrain (e.g. the bristle deflection, which relaxes within a
  millisecond) stay at the equilibrium: the solution is the minimum-norm one in units scaled
  by each state's equilibrium-to-oscillation size.

Assumptions (stated where made): over ``window_s`` the drum's deceleration moves the
equilibrium by much less than the oscillation (it moves the ring by ω̄ ~ 0.02 rad/s against
oscillations of ~1 rad/s) and the oscillation is small enough for the linearisation
(checked afterwards: ``linear_residual_rms`` against the noise).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...models import kernel as k
from ...models.stability import equilibrium_state, frozen_jacobian
from .sensor import FREE as SENSOR_FREE
from .sensor import bounds as sensor_bounds
from .sensor import SensorResponse

STATES = (k.TH_R, k.W_R, k.Z, k.TH_W, k.W_W)  # the frozen Jacobian's order (first n of these)
# state scales: how big a deviation of each state typically is, so that "minimum norm" means
# "closest to the equilibrium" in comparable units (rad, rad/s, m, rad, rad/s)
SCALE = {k.TH_R: 1e-2, k.W_R: 1.0, k.Z: 1e-4, k.TH_W: 1e-2, k.W_W: 1.0}


@dataclass(frozen=True)
class LockState:
    """The state at lock (``estimate_lock_state``): ``y0`` and the channels it came from, each
    channel's residual of the linear fit and noise level, and the ring sensor's fitted response."""
    y0: np.ndarray  # (6,) the full state at lock
    channels: tuple[str, ...]  # the measured channels it was estimated from
    n_samples: int
    linear_residual_rms: dict[str, float]  # per channel, in its unit
    noise_rms: dict[str, float]  # per channel: the noise level its weight came from
    ring_sensor: SensorResponse = SensorResponse()  # the ring sensor's latency and low-pass (sensor.py)


def noise_rms(x: np.ndarray) -> float:
    """White-noise level from second differences (insensitive to a smooth oscillation)."""
    d2 = np.diff(x, 2)
    d2 = d2[np.isfinite(d2)]
    if d2.size < 5:
        return float("nan")
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


# what each measurable channel is, as a function of the 6-state vector (or a trajectory of them)
CHANNELS = {
    "ring_speed_radps": lambda y: y[..., k.W_R],
    "wheel_speed_radps": lambda y: y[..., k.W_W],
    "ring_twist_rad": lambda y: y[..., k.TH_R] - y[..., k.TH_W],  # ring minus hub angle
}


def _output_row(channel: str, n: int) -> np.ndarray:
    """The channel as a linear function of the n-state deviation (the hub angle is 0 on a rigid
    rig, whose model has no hub states)."""
    return CHANNELS[channel](np.eye(k.NY))[list(STATES[:n])]


def estimate_lock_state(p: np.ndarray, tab, *, t_s: np.ndarray, measured: dict[str, np.ndarray],
                        t_lock_s: float, v_lock_mps: float, window_s: float = 0.25,
                        simulate_window=None, refine_above_noise: float = 2.0) -> LockState:
    """The state at ``t_lock_s`` from ``measured`` channels (name -> samples at ``t_s``);
    ``p``/``tab`` packed for the locked model (3 or 5 states) at the event's load.
    ``simulate_window(y0, tau_s) -> (len(tau_s), 6)``, when given, refines the linear estimate
    with the nonlinear model over the same window — where the linear fit's residual exceeds
    ``refine_above_noise`` x a channel's noise (the linearisation is then visibly off)."""
    from scipy.linalg import expm
    n = k.n_states(p)
    y_eq = equilibrium_state(float(v_lock_mps), p, tab)
    jac = frozen_jacobian(float(v_lock_mps), p, tab)
    usable = {c: x for c, x in measured.items() if c in CHANNELS
              if x is not None and not (c == "wheel_speed_radps" and n == 3)}  # rigid rig: the hub is still
    sel = (t_s >= t_lock_s) & (t_s <= t_lock_s + window_s)
    tau = t_s[sel] - t_lock_s
    scale = np.array([SCALE[s] for s in STATES[:n]])
    if tau.size < 2 * n or not usable:
        return LockState(y_eq, (), int(tau.size), {}, {})
    # expm(J τ) at every sample; scaled so that a unit column is a typical deviation of its state
    phi = np.stack([expm(jac * x) for x in tau]) * scale[None, None, :]
    blocks, rhs, names, noise, col, row_tau = [], [], [], {}, 0, []
    n_off = len(usable)
    for c, x in usable.items():
        xs = np.asarray(x, float)[sel]
        ok = np.isfinite(xs)
        if ok.sum() < 2 * n:
            continue
        sd = noise_rms(xs[ok])
        w = 1.0 / sd if np.isfinite(sd) and sd > 0 else 1.0 / max(float(np.std(xs[ok])), 1e-12)
        a = np.zeros((int(ok.sum()), n + n_off))
        a[:, :n] = (_output_row(c, n) @ phi)[ok]
        a[:, n + col] = 1.0  # the channel's offset
        blocks.append(w * a)
        row_tau.append(tau[ok])
        rhs.append(w * (xs[ok] - CHANNELS[c](y_eq)))
        names.append((c, ok, w))
        noise[c] = sd
        col += 1
    if not blocks:
        return LockState(y_eq, (), int(tau.size), {}, {})
    a, b, row_tau = np.vstack(blocks), np.concatenate(rhs), np.concatenate(row_tau)

    def linear(upto_s):
        m = row_tau <= upto_s
        return np.linalg.lstsq(a[m], b[m], rcond=1e-8)[0]

    def state(u):
        y0 = y_eq.copy()
        for i, s in enumerate(STATES[:n]):
            y0[s] += u[i] * scale[i]
        return y0

    sol = linear(window_s)
    resid, start = {}, 0
    for c, ok, w in names:
        m = int(ok.sum())
        r = (a[start:start + m] @ sol - b[start:start + m]) / w
        resid[c] = float(np.sqrt(np.mean(r ** 2)))
        start += m
    # the linear fit is enough where it already leaves only noise; otherwise (large first cycles)
    # refine with the nonlinear model
    needs_refining = any(resid[c] > refine_above_noise * noise[c] for c in resid if np.isfinite(noise[c]))
    sensor = SensorResponse()
    if simulate_window is not None and needs_refining:
        fit = _Refinement(n, state, simulate_window, tau, sel, usable, names)
        floor = sum(int(ok.sum()) for _, ok, _ in names) * refine_above_noise ** 2  # weighted: noise = 1
        none = np.zeros(len(SENSOR_FREE))
        sol = fit.continued(np.r_[sol, none], np.r_[linear(window_s / 4), none], window_s, floor)
        sol, sensor = sol[: -len(SENSOR_FREE)], SensorResponse.of(sol[-len(SENSOR_FREE):])
    return LockState(state(sol), tuple(c for c, _, _ in names), int(tau.size), resid, noise, sensor)


class _Refinement:
    """The fit with the nonlinear model: the first cycles after a hard lock are large (hub speed
    ~8 rad/s after a step; the twist starts ~0.08 rad from its equilibrium, across a stiffness
    table), where the linearisation's error would carry into the whole prediction. A small
    ridge keeps the states the data do not constrain near the equilibrium. The ring sensor's
    latency and low-pass (sensor.py) are fitted with the state, bounded, pulled weakly to none:
    against the hub's speed they are seen as a phase lag and a loss the model cannot make; with
    the ring alone they are what the initial phase absorbs, and stay near none."""

    def __init__(self, n, state, simulate_window, tau, sel, usable, names, *, ridge: float = 1e-2,
                 sensor_ridge: float = 1e-2):
        self.n, self.state, self.sim, self.tau, self.ridge = n, state, simulate_window, tau, ridge
        self.sensor_ridge = sensor_ridge
        self.data = [(c, np.asarray(usable[c], float)[sel], ok, w) for c, ok, w in names]
        self.n_sensor = len(SENSOR_FREE)
        self._last = (None, None)  # (key, trajectory) of the latest simulation

    def trajectory(self, u, upto_s) -> np.ndarray:
        """The model over the window from the state part of ``u``. The last one is kept: a
        finite-difference Jacobian steps the channel offsets and the sensor's parameters one at a
        time with the state unchanged, and those need no new simulation (fewer than half of the
        fit's simulations are then run; the result is the same, bit for bit)."""
        key = (u[: self.n].tobytes(), float(upto_s))
        if self._last[0] != key:
            self._last = (key, self.sim(self.state(u), self.tau[self.tau <= upto_s]))
        return self._last[1]

    def residuals(self, u, upto_s):
        m = self.tau <= upto_s
        y = self.trajectory(u, upto_s)
        sensor = SensorResponse.of(u[-self.n_sensor:])
        parts = [self.ridge * u[: self.n], self.sensor_ridge * u[-self.n_sensor:]]
        for j, (c, xs, ok, w) in enumerate(self.data):
            keep = ok[m]
            out = CHANNELS[c](y)
            if c == "ring_speed_radps":
                out = sensor.apply(self.tau[m], out)
            pred = out[keep] + u[self.n + j]
            parts.append(np.where(np.isfinite(pred), w * (pred - xs[m][keep]), 1e6))
        return np.concatenate(parts)

    def continued(self, u_whole, u_quarter, window_s: float, floor: float) -> np.ndarray:
        """Continuation over growing windows (a quarter, a half, all of it): a long window from a
        poor start ends in a local minimum once the phase error passes half a cycle. Two starts:
        the linear fit over the whole window and over its first quarter (better when the first
        cycles are large, where the linearisation is poor); the second is tried only when the
        first leaves a cost above ``floor``. The lowest cost wins, the linear fit included."""
        best = (self.cost(u_whole, window_s), u_whole)
        for u0 in (u_whole, u_quarter):
            u = u0
            for frac in (0.25, 0.5, 1.0):
                u = self.solve(u, frac * window_s)
            cost = self.cost(u, window_s)
            if cost < best[0]:
                best = (cost, u)
            if best[0] <= floor:
                break
        return best[1]

    def cost(self, u, upto_s) -> float:
        r = self.residuals(u, upto_s)
        return float(r @ r)

    def solve(self, u0, upto_s):
        from scipy import optimize
        try:
            s_lo, s_hi = sensor_bounds([c for c, *_ in self.data])
            lo = np.r_[np.full(u0.size - self.n_sensor, -np.inf), s_lo]
            hi = np.r_[np.full(u0.size - self.n_sensor, np.inf), s_hi]
            res = optimize.least_squares(self.residuals, np.clip(u0, lo, hi), args=(upto_s,), method="trf",
                                         x_scale=1.0, bounds=(lo, hi), max_nfev=10 * u0.size, ftol=1e-3, xtol=1e-3)
        except (ValueError, FloatingPointError):
            return u0
        return res.x if np.all(np.isfinite(res.x)) else u0
