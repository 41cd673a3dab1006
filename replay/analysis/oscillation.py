"""The measured torsional oscillation: band-pass around the model's mode, envelope, windowed
growth rate sigma_meas(t) with a standard error, and the speed where it turns positive.

Choices (parameters in ``OscillationOptions``):
- band: the model's mode frequency x [1 - rel_band, 1 + rel_band], 4th-order Butterworth, zero phase
  (sosfiltfilt) for the offline analysis, causal (sosfilt) for live replay;
- envelope: |analytic signal| (scipy.signal.hilbert);
- sigma_meas: least-squares slope of ln(envelope) over a sliding window; its standard error uses
  the number of *independent* samples in the window, about 2 x bandwidth x window (the envelope is
  smooth on the bandwidth's time scale), not the raw sample count;
- v*_measured: the first speed, going down in speed, where sigma_meas turns from significantly
  negative to significantly positive (mean sigma/se beyond ``z_min`` on each side) above ``floor_mps``; refined by a weighted linear fit sigma = a + b v over the windows
  within ``fit_span_mps`` of it, v* = -a/b, with a 95 % interval from the fit's covariance; the
  oscillation must also regrow to ``min_regrowth`` of its post-lock amplitude (see v_star_from_growth).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal


@dataclass(frozen=True)
class OscillationOptions:
    rel_band: float = 0.35
    window_s: float = 0.3
    step_s: float = 0.025
    edge_s: float = 0.15  # dropped at both ends of an event (filter transients, lock shock)
    floor_mps: float = 1.0
    fit_span_mps: float = 1.5
    z_min: float = 2.0  # mean |sigma|/se each side of a sign change for it to count
    min_regrowth: float = 0.2  # ... and the envelope must regrow to this fraction of its post-lock level
    order: int = 4


@dataclass(frozen=True)
class Oscillation:
    t_s: np.ndarray  # samples of the event
    band_radps: np.ndarray  # band-passed ring speed
    envelope_radps: np.ndarray
    frequency_hz: float  # centre of the band


@dataclass(frozen=True)
class GrowthSeries:
    t_s: np.ndarray  # window centres
    v_mps: np.ndarray  # mean drum speed in each window
    sigma_per_s: np.ndarray
    sigma_se_per_s: np.ndarray


@dataclass(frozen=True)
class VStar:
    v_star_mps: float | None
    ci_mps: tuple[float, float] | None
    reason: str  # how it was found, or why there is none


def band_pass(t_s: np.ndarray, x: np.ndarray, frequency_hz: float, opt: OscillationOptions,
              *, causal: bool = False) -> Oscillation:
    """Band-passed signal and envelope on a uniform grid at the median sample period (IIR filters
    assume uniform samples; jitter and dropped frames are interpolated over one sample at most)."""
    t_s = np.asarray(t_s, float)
    dt = float(np.median(np.diff(t_s)))
    grid = t_s[0] + dt * np.arange(int(np.floor((t_s[-1] - t_s[0]) / dt)) + 1)
    ok = np.isfinite(x)
    x = np.interp(grid, t_s[ok], np.asarray(x, float)[ok])
    t_s = grid
    fs = 1.0 / dt
    lo = frequency_hz * (1 - opt.rel_band)
    hi = min(frequency_hz * (1 + opt.rel_band), 0.45 * fs)
    sos = signal.butter(opt.order, [lo, hi], btype="band", fs=fs, output="sos")
    x = x - np.mean(x)
    if causal:
        y = signal.sosfilt(sos, x)
    else:
        padlen = min(3 * (2 * len(sos) + 1), x.size - 1)
        y = signal.sosfiltfilt(sos, x, padlen=padlen)
    # the analytic signal's end effects spread about a period: pad by mirroring, then crop
    pad = min(y.size - 1, int(round(2.0 / frequency_hz * fs)))
    env = np.abs(signal.hilbert(np.pad(y, pad, mode="reflect")))[pad: pad + y.size] if pad > 0 else np.abs(signal.hilbert(y))
    return Oscillation(t_s, y, env, float(frequency_hz))


def growth_series(osc: Oscillation, t_v_s: np.ndarray, v_mps: np.ndarray, opt: OscillationOptions,
                  *, t_from_s: float | None = None, t_to_s: float | None = None) -> GrowthSeries:
    """sigma_meas in sliding windows; ``v_mps`` (sampled at ``t_v_s``) gives each window's speed."""
    t, env = osc.t_s, osc.envelope_radps
    ok = np.isfinite(v_mps)
    v_mps = np.interp(t, np.asarray(t_v_s)[ok], np.asarray(v_mps)[ok])
    lo = t[0] + opt.edge_s if t_from_s is None else t_from_s
    hi = t[-1] - opt.edge_s if t_to_s is None else t_to_s
    bandwidth_hz = 2 * opt.rel_band * osc.frequency_hz
    centres = np.arange(lo + opt.window_s / 2, hi - opt.window_s / 2 + 1e-12, opt.step_s)
    out = np.full((centres.size, 4), np.nan)
    ln = np.log(np.maximum(env, 1e-12))
    for k, c in enumerate(centres):
        m = (t >= c - opt.window_s / 2) & (t < c + opt.window_s / 2)
        n = int(m.sum())
        if n < 8:
            continue
        tt = t[m] - c
        A = np.c_[np.ones(n), tt]
        coef, *_ = np.linalg.lstsq(A, ln[m], rcond=None)
        resid = ln[m] - A @ coef
        n_eff = max(3.0, min(n, 2 * bandwidth_hz * opt.window_s))
        s2 = float(resid @ resid) / max(n - 2, 1)
        se = np.sqrt(s2 / float(tt @ tt - tt.sum() ** 2 / n)) * np.sqrt(n / n_eff)
        out[k] = c, float(np.nanmean(v_mps[m])), coef[1], se
    ok = np.isfinite(out[:, 2])
    return GrowthSeries(*(out[ok, i] for i in range(4)))


def v_star_from_growth(g: GrowthSeries, opt: OscillationOptions, osc: Oscillation | None = None) -> VStar:
    """The speed where sigma_meas turns from negative to positive as the drum slows.

    With ``osc``, a turn also needs the oscillation to grow back to ``min_regrowth`` of its
    amplitude just after lock: an oscillation that decayed to a residue and wobbles there
    (forced by the deceleration, or noise) has not turned unstable."""
    keep = np.isfinite(g.v_mps) & (g.v_mps > opt.floor_mps)
    if keep.sum() < 4:
        return VStar(None, None, f"fewer than 4 growth-rate windows above {opt.floor_mps:g} m/s")
    order = np.argsort(-g.v_mps[keep])  # fast to slow
    v, s, se = g.v_mps[keep][order], g.sigma_per_s[keep][order], g.sigma_se_per_s[keep][order]
    neg = s < 0
    turn = np.flatnonzero(neg[:-1] & ~neg[1:])
    top = slice(0, min(4, s.size))
    if np.mean(s[top] / se[top]) > opt.z_min:
        return VStar(None, None, f"sigma_meas is already positive at the highest speeds ({v[0]:.2f} m/s): the "
                                 "oscillation grows from the lock on, so v* is above this test's speed range "
                                 "(test from a higher speed)")
    if not neg.any():
        return VStar(None, None, f"sigma_meas is never negative above {opt.floor_mps:g} m/s: "
                                 "unstable over the whole event (v* above the lock speed?)")
    if turn.size == 0:
        return VStar(None, None, f"sigma_meas stays negative down to {v[-1]:.2f} m/s: stable above the "
                                 f"{opt.floor_mps:g} m/s floor")
    # a turn counts only if sigma is significantly negative just above it and significantly
    # positive just below it (noise around sigma ~ 0 flickers the sign, e.g. a decayed mode)
    v0 = None
    for k in turn:
        vk = 0.5 * (v[k] + v[k + 1])
        above = (v > vk) & (v <= vk + opt.fit_span_mps)
        below = (v < vk) & (v >= vk - opt.fit_span_mps)
        if above.sum() >= 2 and below.sum() >= 2 and np.mean(s[above] / se[above]) < -opt.z_min \
                and np.mean(s[below] / se[below]) > opt.z_min:
            v0 = vk
            break
    if v0 is None:
        return VStar(None, None, f"sigma_meas changes sign only within its noise (|sigma|/se < {opt.z_min:g}) "
                                 f"above {opt.floor_mps:g} m/s: no de-stabilizing speed there")
    if osc is not None:
        t_turn = float(np.interp(-v0, -v, g.t_s[keep][order]))
        early = osc.envelope_radps[(osc.t_s >= osc.t_s[0] + opt.edge_s) & (osc.t_s < osc.t_s[0] + opt.edge_s + 0.2)]
        late = osc.envelope_radps[(osc.t_s > t_turn) & (osc.t_s <= osc.t_s[-1] - opt.edge_s)]
        if early.size and late.size and late.max() < opt.min_regrowth * np.median(early):
            return VStar(None, None, f"sigma_meas turns positive at {v0:.2f} m/s but the oscillation only grows to "
                                     f"{late.max():.3g} rad/s, {100 * late.max() / np.median(early):.1f} % of its "
                                     f"amplitude after lock (< {100 * opt.min_regrowth:g} %): a residue, not a "
                                     f"de-stabilization")
    near = np.abs(v - v0) <= opt.fit_span_mps
    if near.sum() < 4:
        return VStar(float(v0), None, "sign change found, too few windows around it for an interval")
    w = 1.0 / np.maximum(se[near], 1e-9) ** 2
    A = np.c_[np.ones(int(near.sum())), v[near]]
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    a, b = cov @ (A.T @ (w * s[near]))
    # windows overlap (step < window): inflate the covariance by the overlap factor
    cov = cov * max(1.0, opt.window_s / opt.step_s)
    if not b < 0:
        return VStar(float(v0), None, "sign change found, but sigma does not fall with speed around it")
    vs = -a / b
    grad = np.array([-1 / b, a / b ** 2])
    sd = float(np.sqrt(grad @ cov @ grad))
    return VStar(float(vs), (float(vs - 1.96 * sd), float(vs + 1.96 * sd)),
                 "sigma_meas = 0 from a weighted linear fit of sigma_meas against drum speed")
