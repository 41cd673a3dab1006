"""The model run beside a measured event.

- Prediction: the 5-state model (3-state on a rigid rig) from the measured state at lock —
  ring speed, hub speed and ring-to-hub twist as measured (smoothed over ``seed_window_s``),
  the hub angle such that the integrated hub speed oscillates about the suspension's
  equilibrium, the bristle state at the locked equilibrium (not measured) — with the drum
  *driven* by the measured drum speed and load (``drum="driven"``), so errors in the road-load
  model do not leak into the ring prediction.
- sigma_model(t) = sigma(v_drum(t), F_z(t)): the frozen-speed growth rate at the measured
  speed and load, and its frequency.
- v*_model: the Hopf speed at the event's mean load, with the range it spans over the load's
  2-sigma band as its interval.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...models import Drive, Rig, Tire, crossings, pack
from ...models import kernel as k
from ...models.simulate import simulate
from ...models.stability import growth_rate_packed


@dataclass(frozen=True)
class ModelOptions:
    seed_window_s: float = 0.004
    hub_window_s: float = 0.3
    drive_smooth_s: float = 0.05  # moving-average span of the measured drum speed and load
    sigma_rate_hz: float = 100.0  # sigma_model sampled at this rate
    model: int | None = None  # None: the rig's suspension decides (rigid -> 3, compliant -> 5)


@dataclass(frozen=True)
class ModelRun:
    t_s: np.ndarray
    ring_speed_radps: np.ndarray  # predicted, NaN after the solver stopped
    status: str
    sigma_t_s: np.ndarray
    sigma_per_s: np.ndarray
    frequency_hz: np.ndarray
    v_star_mps: float | None
    v_star_ci_mps: tuple[float, float] | None
    normal_load_n: float
    frequency_at_lock_hz: float


def sigma_model(tire: Tire, rig: Rig, v_mps: np.ndarray, fz_n: np.ndarray, *, model=None):
    p, tab = pack(tire, rig, model=model)
    sig = np.full(v_mps.size, np.nan)
    freq = np.full(v_mps.size, np.nan)
    for i, (v, fz) in enumerate(zip(v_mps, fz_n, strict=True)):
        if not (np.isfinite(v) and np.isfinite(fz) and v > 0 and fz > 0):
            continue
        p[k.FZ] = fz
        g = growth_rate_packed(float(v), p, tab)
        sig[i], freq[i] = g.sigma_per_s[0], g.frequency_hz[0]
    return sig, freq


def v_star_model(tire: Tire, rig: Rig, fz_n: np.ndarray, *, model=None):
    fz = fz_n[np.isfinite(fz_n)]
    mean = float(np.mean(fz))
    sd = float(np.std(fz))
    at = {}
    for load in (mean, mean - 2 * sd, mean + 2 * sd):
        at[load] = crossings(tire, rig, model=model, normal_load_n=load).v_star_mps if load > 0 else None
    v = at[mean]
    others = [x for x in at.values() if x is not None]
    ci = (min(others), max(others)) if v is not None and others else None
    return v, ci, mean


def seed_state(tire: Tire, rig: Rig, t, ring, wheel, twist, v_lock, fz, t_lock, opt: ModelOptions) -> np.ndarray:
    p, tab = pack(tire, rig, model=opt.model, normal_load_n=fz)
    y = np.zeros(k.NY)
    k.equilibrium(float(v_lock), p, tab, y)
    m = np.abs(t - t_lock) <= opt.seed_window_s
    y[k.W_R] = float(np.nanmean(ring[m]))
    if p[k.SUSP] == k.SUSP_COMPLIANT:
        y[k.W_W] = float(np.nanmean(wheel[m]))
        # the hub angle is not measured, its speed is: integrate the hub speed over the first
        # ``hub_window_s`` after lock and place the lock angle so that the hub oscillates about
        # the suspension's equilibrium deflection (instead of assuming it starts there)
        a = (t >= t_lock) & (t <= t_lock + opt.hub_window_s) & np.isfinite(wheel)
        if a.sum() > 10:
            ang = np.concatenate([[0.0], np.cumsum(0.5 * (wheel[a][1:] + wheel[a][:-1]) * np.diff(t[a]))])
            y[k.TH_W] = y[k.TH_W] - float(np.mean(ang))
    if twist is not None and np.isfinite(twist[m]).any():
        y[k.TH_R] = y[k.TH_W] + float(np.nanmean(twist[m]))
    return y


def _smooth(t: np.ndarray, x: np.ndarray, span_s: float) -> np.ndarray:
    """Centred moving average over ``span_s`` (shorter at the ends, where fewer samples exist)."""
    n = max(1, int(round(span_s / float(np.median(np.diff(t))))))
    if n < 2 or x.size < n:
        return x
    kernel = np.ones(n)
    return np.convolve(x, kernel, mode="same") / np.convolve(np.ones_like(x), kernel, mode="same")


def run_alongside(tire: Tire, rig: Rig, frame, i_lock: int, i_end: int, opt: ModelOptions = ModelOptions()) -> ModelRun:
    t = frame["t_s"].to_numpy()
    ev = slice(i_lock, i_end)
    te = t[ev]
    v = frame["dyno_speed_mps"].to_numpy()[ev]
    fz = frame["normal_load_n"].to_numpy()[ev]
    ok = np.isfinite(v) & np.isfinite(fz)
    fz_mean = float(np.nanmean(fz))
    twist = frame["ring_twist_rad"].to_numpy() if "ring_twist_rad" in frame.columns else None
    y0 = seed_state(tire, rig, t, frame["ring_speed_radps"].to_numpy(), frame["wheel_speed_radps"].to_numpy(),
                    twist, v[0], fz_mean, t[i_lock], opt)
    # the drive: measured speed and load from the lock on (clamped >= 0: the drum does not reverse),
    # smoothed over drive_smooth_s: the sensors' noise is not a load on the tire (fed through, the
    # load cell's 12 N of noise acts as a random torque on the ring), and drum and load change
    # slowly next to the torsional mode
    drive = Drive(te[ok] - te[0], np.maximum(_smooth(te[ok], v[ok], opt.drive_smooth_s), 0.0),
                  _smooth(te[ok], fz[ok], opt.drive_smooth_s))
    dur = float(te[-1] - te[0])
    res = simulate(tire, rig, y0=y0, t_end_s=dur, t_eval_s=te - te[0], model=opt.model, drum="driven",
                   drive=drive, normal_load_n=fz_mean)
    step = max(1, int(round(1.0 / (opt.sigma_rate_hz * np.median(np.diff(te))))))
    ts = te[::step]
    sig, freq = sigma_model(tire, rig, v[::step], fz[::step], model=opt.model)
    vs, ci, load = v_star_model(tire, rig, fz, model=opt.model)
    f_lock = float(freq[np.isfinite(freq)][0]) if np.isfinite(freq).any() else float("nan")
    return ModelRun(te, res.ring_speed_radps,
                    res.message, ts, sig, freq, vs, ci, load, f_lock)
