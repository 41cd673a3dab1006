"""C_T and K_T from the torsional oscillation after lock, by output error on the measured speeds.

The rig measures ring and hub speed; their difference is the twist rate, so the twist is
∫(ω_ring − ω_hub) dt up to a constant and a drift. Rather than reconstruct it and fit damped
sinusoids to it (the frozen-speed modes: biased where the first cycles are large, e.g. after a
step brake, across a stiffness table), the measured speeds themselves are fitted with the
model: the parameters ``ct`` (C_T) and ``kt`` (a factor on the sidewall stiffness law: the
constant K_T, or every tangent of the table) together with the state at lock (deviation from
the locked equilibrium, which moves with K_T) and each channel's offset, by least squares of
the simulated against the measured speeds (and twist, when mapped) over ``window_s`` after
lock, each channel weighted by its own noise. The drum is driven by the measured speed and
load, as in the model alongside.

Reported stiffness: the effective (tangent) K_T at the lock's equilibrium twist, what a
constant-K_T model of the same tire would need.

Assumptions: the friction law (μ_s, μ_c, v_s, α: fitted before from the drum, or the tire
file's), the bristle parameters, inertias and the rig's suspension are right; the state at
lock starts from lock_state's estimate.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...models import kernel as k
from ...models import pack
from ...models.errors import IdentificationError
from ...models.identify import lack_of_fit_factor
from ...models.params import Rig, Tire
from ...models.simulate import simulate
from ...models.stability import equilibrium_state, tangent_kt_at
from ...models.uncertainty import scaled_stiffness
from .lock_state import CHANNELS, SCALE, STATES, noise_rms
from .sensor import FREE as SENSOR_FREE
from .sensor import bounds as sensor_bounds
from .sensor import SensorResponse

TORSION_PARAMETERS = ("ct", "kt")


def with_torsion(tire: Tire, *, ct: float | None = None, kt_factor: float = 1.0) -> Tire:
    """The tire with C_T replaced and its stiffness law scaled by ``kt_factor``."""
    out = tire if ct is None else dataclasses.replace(tire, ct_nms_per_rad=float(ct))
    return scaled_stiffness(out, kt_factor)


@dataclass(frozen=True)
class TorsionFit:
    """C_T and the stiffness factor fitted to the oscillation after lock (``fit_torsion``) with their
    se, the tangent K_T at lock, the channels measured and fitted over the window, their residuals
    and noise, and the ring sensor's response fitted with them."""
    ct_nms_per_rad: float
    ct_se_nms_per_rad: float  # statistical (the fit's covariance); NaN when C_T was held
    kt_factor: float  # on the tire file's stiffness law
    kt_factor_se: float
    kt_at_lock_nm_per_rad: float  # the tangent stiffness at the lock's equilibrium twist
    kt_at_lock_se_nm_per_rad: float
    free: tuple[str, ...]
    t_s: np.ndarray  # the fitted window (log time)
    measured: dict  # channel -> samples over the window
    fitted: dict  # channel -> the model's prediction there (offsets included)
    residual_rms: dict  # channel -> rms residual
    noise_rms: dict  # channel -> the noise level its weight came from
    correlation: float  # between ln C_T and ln K_T factor (NaN unless both free)
    ring_sensor: SensorResponse = SensorResponse()  # the ring sensor's latency and low-pass, fitted too


class _Problem:
    """Parameters u = [ln(C_T / C_T file) and/or ln(K_T factor), state deviation at lock (scaled),
    one offset per channel]; residuals of the simulated against the measured channels."""

    def __init__(self, tire, rig, *, free, data, tau, v_lock_mps, normal_load_n, drive, model):
        self.tire, self.rig, self.free, self.data, self.tau = tire, rig, free, data, tau
        self.v_lock, self.fz, self.drive, self.model = float(v_lock_mps), normal_load_n, drive, model
        p0, _ = pack(tire, rig, model=model, normal_load_n=normal_load_n)
        self.n = k.n_states(p0)
        self.scale = np.array([SCALE[s] for s in STATES[: self.n]])

    def tire_of(self, u) -> Tire:
        f = self.free
        ct = float(np.exp(u[f.index("ct")])) * self.tire.ct_nms_per_rad if "ct" in f else None
        return with_torsion(self.tire, ct=ct, kt_factor=self.kt_factor(u))

    def kt_factor(self, u) -> float:
        return float(np.exp(u[self.free.index("kt")])) if "kt" in self.free else 1.0

    def equilibrium(self, t: Tire) -> np.ndarray:
        p, tab = pack(t, self.rig, model=self.model, normal_load_n=self.fz)
        return equilibrium_state(self.v_lock, p, tab)

    def u0(self, y0_guess) -> np.ndarray:
        y_eq = self.equilibrium(self.tire)
        dev = [(y0_guess[s] - y_eq[s]) / self.scale[i] for i, s in enumerate(STATES[: self.n])]
        return np.concatenate([np.zeros(len(self.free)), dev, np.zeros(len(self.data)), np.zeros(len(SENSOR_FREE))])

    def bounds(self, size: int):
        """The ring sensor's latency and low-pass (the last parameters) are bounded; the rest free."""
        ns = len(SENSOR_FREE)
        s_lo, s_hi = sensor_bounds([c for c, *_ in self.data])
        return np.r_[np.full(size - ns, -np.inf), s_lo], np.r_[np.full(size - ns, np.inf), s_hi]

    def predict(self, u, upto_s):
        t = self.tire_of(u)
        y0 = self.equilibrium(t)
        nf = len(self.free)
        for i, s in enumerate(STATES[: self.n]):
            y0[s] += u[nf + i] * self.scale[i]
        m = self.tau <= upto_s
        res = simulate(t, self.rig, y0=y0, t_end_s=float(self.tau[m][-1]), t_eval_s=self.tau[m], model=self.model,
                       drum="driven", drive=self.drive, normal_load_n=self.fz)
        sensor = SensorResponse.of(u[-len(SENSOR_FREE):])  # the ring sensor's own response (sensor.py)
        out = {}
        for j, (c, *_) in enumerate(self.data):
            y = CHANNELS[c](res.y)
            out[c] = (sensor.apply(self.tau[m], y) if c == "ring_speed_radps" else y) + u[nf + self.n + j]
        return out

    def residuals(self, u, upto_s):
        pred = self.predict(u, upto_s)
        m = self.tau <= upto_s
        nf = len(self.free)
        # a weak pull of the state towards the equilibrium, and of the sensor's response to none
        parts = [1e-2 * u[nf: nf + self.n], 1e-2 * u[-len(SENSOR_FREE):]]
        for c, xs, ok, w, _ in self.data:
            r = pred[c][ok[m]] - xs[m][ok[m]]
            parts.append(np.where(np.isfinite(r), w * r, 1e6))
        return np.concatenate(parts)

    def solve(self, u, upto_s, *, max_nfev=40):
        from scipy import optimize
        try:
            lo, hi = self.bounds(u.size)
            return optimize.least_squares(self.residuals, np.clip(u, lo, hi), args=(upto_s,), method="trf",
                                          x_scale="jac", bounds=(lo, hi), max_nfev=max_nfev, diff_step=1e-4)
        except (ValueError, FloatingPointError) as exc:
            raise IdentificationError(f"the torsion fit failed: {exc}") from None


def _channel_data(measured, sel, n):
    """(channel, samples in the window, finite mask, weight 1/noise, noise) per usable channel."""
    data = []
    for c, x in measured.items():
        if c not in CHANNELS or x is None or (c == "wheel_speed_radps" and n == 3):  # rigid rig: the hub is still
            continue
        xs = np.asarray(x, float)[sel]
        ok = np.isfinite(xs)
        if ok.sum() < 50:
            continue
        sd = noise_rms(xs[ok])
        w = 1.0 / sd if np.isfinite(sd) and sd > 0 else 1.0 / max(float(np.std(xs[ok])), 1e-12)
        data.append((c, xs, ok, w, sd))
    return data


KT_STARTS = (0.6, 0.85, 1.2, 1.7)  # the first span's starting stiffness factors (see fit_torsion)


def fit_torsion(tire: Tire, rig: Rig, *, t_s: np.ndarray, measured: dict[str, np.ndarray], t_lock_s: float,
                v_lock_mps: float, normal_load_n: float, drive, y0_guess: np.ndarray,
                free: tuple[str, ...] = TORSION_PARAMETERS, window_s: float = 0.4,
                model: int | None = None, max_residual_to_noise: float = 5.0,
                max_residual_to_signal: float = 0.25, kt_starts: tuple[float, ...] = KT_STARTS) -> TorsionFit:
    """Fit the ``free`` torsion parameters over ``window_s`` after ``t_lock_s`` (see module doc).
    ``drive`` drives the drum from the lock on (time 0 = lock); ``y0_guess`` is the state at
    lock estimated with the tire file's values. A fit whose residual exceeds both
    ``max_residual_to_noise`` x a channel's noise and ``max_residual_to_signal`` x its signal
    does not describe the event: refused. ``kt_starts``: the stiffness factors the first span starts
    from (the tire file's may be far off; a refit from a fitted tire needs only ``(1.0,)``)."""
    free = tuple(x for x in TORSION_PARAMETERS if x in free)
    sel = (t_s >= t_lock_s) & (t_s <= t_lock_s + window_s)
    tau = t_s[sel] - t_lock_s
    n = k.n_states(pack(tire, rig, model=model)[0])
    data = _channel_data(measured, sel, n)
    if not data or tau.size < 50:
        raise IdentificationError(f"too few samples in the {window_s:g} s after lock to fit {', '.join(free)}")
    pb = _Problem(tire, rig, free=free, data=data, tau=tau, v_lock_mps=v_lock_mps, normal_load_n=normal_load_n,
                  drive=drive, model=model)
    # continuation: the first cycles only, then twice as long, up to the whole window — from a
    # stiffness 30 % off the phase error passes half a cycle within a few cycles, and a fit over
    # the whole window from there ends in a local minimum. On the first span, a few starting
    # stiffness factors (the file's value may be far off); the lowest cost goes on.
    spans = [w for w in (0.05, 0.1, 0.2) if w < window_s] + [window_s]
    u0 = pb.u0(y0_guess)
    starts = [u0]
    if "kt" in free:
        starts = [np.where(np.arange(u0.size) == free.index("kt"), np.log(fk), u0) for fk in kt_starts]
    res = min((pb.solve(u, spans[0], max_nfev=15) for u in starts), key=lambda r: r.cost)
    for span in spans[1:]:
        res = pb.solve(res.x, span)
    return _result(pb, res, t_s[sel], max_residual_to_noise, max_residual_to_signal)


def _result(pb: _Problem, res, t_window, max_residual_to_noise, max_residual_to_signal) -> TorsionFit:
    u, free = res.x, pb.free
    m = sum(int(ok.sum()) for _, _, ok, _, _ in pb.data)
    s2 = 2 * res.cost / max(1, m - u.size)
    # the residuals are in units of each channel's noise: the share beyond it, if systematic
    # (a law the model cannot follow), widens the covariance by its autocorrelation (identify.py)
    cov = np.linalg.pinv(res.jac.T @ res.jac) * s2 * lack_of_fit_factor(res.fun[res.fun.size - m:], noise_sd=1.0)
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    pred = pb.predict(u, pb.tau[-1])
    rms = {c: float(np.sqrt(np.nanmean((pred[c][ok] - xs[ok]) ** 2))) for c, xs, ok, _, _ in pb.data}
    noise = {c: sd for c, _, _, _, sd in pb.data}
    signal = {c: float(np.std(xs[ok])) for c, xs, ok, _, _ in pb.data}
    for c in rms:  # far above the noise and a good part of the signal itself: not a description of it
        if rms[c] > max_residual_to_noise * noise[c] and rms[c] > max_residual_to_signal * signal[c]:
            raise IdentificationError(f"the model does not follow the oscillation after lock ({c}: residual "
                                      f"{rms[c]:.3g} against noise {noise[c]:.2g} and signal {signal[c]:.3g})")
    fitted_tire = pb.tire_of(u)
    ct = fitted_tire.ct_nms_per_rad
    ct_se = ct * se[free.index("ct")] if "ct" in free else float("nan")
    fk = pb.kt_factor(u)
    fk_se = fk * se[free.index("kt")] if "kt" in free else float("nan")
    kt_lock = tangent_kt_at(fitted_tire, pb.rig, pb.v_lock, normal_load_n=pb.fz)
    corr = float(cov[0, 1] / (se[0] * se[1])) if len(free) == 2 and se[0] > 0 and se[1] > 0 else float("nan")
    return TorsionFit(float(ct), float(ct_se), fk, float(fk_se), float(kt_lock),
                      float(kt_lock * fk_se / fk) if "kt" in free else float("nan"), free, t_window,
                      {c: xs for c, xs, *_ in pb.data}, pred, rms, noise, corr,
                      SensorResponse.of(u[-len(SENSOR_FREE):]))
