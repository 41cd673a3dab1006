"""Step 1 of the estimate: the growth mode's amplitude on short windows after lock.

On each window (``periods`` of the mode, stepped by ``step_fraction`` of it) the ring speed is
fitted by least squares as a slow quadratic trend + the growth mode as a sinusoid whose complex
amplitude varies linearly over the window + the model's other oscillatory modes as nuisance
sinusoids (those the window can resolve). Frequencies come from the model at the window's drum
speed; the growth mode's is scaled once by the factor the data's phase drift gives (the
model's stiffness may be off). At the ends of the event the windows are truncated to the data:
no filter or Hilbert transform, so no end transients, and only a quarter window is lost at
each end. Each amplitude has a standard error from the window's own residuals (any noise
level, any sample rate).

Windows whose slip-speed oscillation R*A exceeds ``max_slip_ratio`` of the drum speed are marked
unused from the first such window after small ones on: the oscillation is no longer small
next to the slip speed (towards stick-slip) and the linear growth rate does not describe it
(assumption, a parameter).
"""
from __future__ import annotations

import numpy as np

from .mode_model import ModeModel
from .oscillation import EMPTY_AMPLITUDE, AmplitudeSeries, EstimatorOptions, uniform


def _window_fit(tt: np.ndarray, x: np.ndarray, f_hz: float, others_hz) -> tuple | None:
    """(complex amplitude c0 at the centre, its slope c1, the variance of each component of c0);
    None when the window cannot carry the fit. ``x`` (n, m): m signals on the same samples, fitted
    at once (each of the three then an array of m)."""
    w = 2 * np.pi * f_hz * tt
    cols = [np.ones_like(tt), tt, tt ** 2, np.cos(w), tt * np.cos(w), np.sin(w), tt * np.sin(w)]
    for f in others_hz:
        wo = 2 * np.pi * f * tt
        cols += [np.cos(wo), np.sin(wo)]
    X = np.stack(cols, axis=1)
    n, p = X.shape
    if n < p + 6:
        return None
    coef, _, rank, _ = np.linalg.lstsq(X, x, rcond=None)
    if rank < p:
        return None
    resid = x - X @ coef
    inv = np.linalg.inv(X.T @ X)
    if x.ndim == 2:  # one residual variance per signal
        s2 = np.sum(resid ** 2, axis=0) / (n - p)
        return coef[3] - 1j * coef[5], coef[4] - 1j * coef[6], 0.5 * s2 * (inv[3, 3] + inv[5, 5])
    cov = float(resid @ resid) / (n - p) * inv
    # x = Re{c e^{i w t}} with c = a - i b: c(t) = c0 + c1 t
    return complex(coef[3], -coef[5]), complex(coef[4], -coef[6]), 0.5 * (cov[3, 3] + cov[5, 5])


def _resolvable(freqs: np.ndarray, f_main: float, span_s: float, nyquist_hz: float) -> list[float]:
    """The nuisance modes a window can separate from the growth mode."""
    return [float(f) for f in freqs if np.isfinite(f) and f < 0.9 * nyquist_hz and abs(f - f_main) > 1.5 / span_s]


def _windows(t, x, v_on_t, mm: ModeModel, opt: EstimatorOptions, ratio: float) -> np.ndarray:
    """Rows (t_c, v_c, f, |c0|, se, phase drift [rad/s]) of every window that could be fitted."""
    t0, t1 = float(t[0]), float(t[-1])
    nyq = 0.5 / float(t[1] - t[0])
    rows = []
    c = t0
    while c <= t1:
        v_c = float(np.interp(c, t, v_on_t))
        fr = mm.frequencies(max(v_c, 0.0))
        f = fr[0] * ratio
        if not np.isfinite(f) or f <= 0:
            break
        width = opt.periods / f
        if c < t0 + 0.25 * width:
            c = t0 + 0.25 * width
            continue
        if c > t1 - 0.25 * width:
            last = t1 - 0.25 * width  # one last window flush with the end of the data
            if rows and last - rows[-1][0] > 0.25 * opt.step_fraction * width:
                c = last
            else:
                break
        lo, hi = max(t0, c - width / 2), min(t1, c + width / 2)
        m = (t >= lo) & (t <= hi)
        res = _window_fit(t[m] - c, x[m], f, _resolvable(fr[1:], f, hi - lo, nyq))
        if res is not None:
            c0, c1, var = res
            rows.append((c, v_c, f, abs(c0), np.sqrt(var), (c1 / c0).imag if abs(c0) > 0 else 0.0))
        if c >= t1 - 0.25 * width - 1e-12:
            break
        c += opt.step_fraction * width
    return np.array(rows).reshape(-1, 6)


def _frequency_ratio(rows: np.ndarray) -> float:
    """The data's frequency over the model's: weighted median of 1 + drift / (2 pi f) over the
    windows where the mode stands out of the noise, weights (A / se)^2."""
    good = rows[:, 3] > 3 * rows[:, 4]
    if good.sum() < 3:
        return 1.0
    rel = 1.0 + rows[good, 5] / (2 * np.pi * rows[good, 2])
    w = (rows[good, 3] / rows[good, 4]) ** 2
    o = np.argsort(rel)
    cw = np.cumsum(w[o])
    return float(np.clip(rel[o][np.searchsorted(cw, 0.5 * cw[-1])], 0.7, 1.3))


def _linear_regime(v: np.ndarray, amp: np.ndarray, radius_m: float, opt: EstimatorOptions) -> np.ndarray:
    used = (v >= opt.v_min_mps) & np.isfinite(v)
    big = radius_m * amp > opt.max_slip_ratio * np.maximum(v, 1e-6)
    small_seen = np.cumsum(~big) > 0
    # leading big windows are skipped; from the first big window after a small one, all are out
    cut = np.flatnonzero(big & np.concatenate([[False], small_seen[:-1]]))
    if cut.size:
        used[cut[0]:] = False
    return used & ~big


def local_amplitude(t_s: np.ndarray, ring_radps: np.ndarray, v_t_s: np.ndarray, v_mps: np.ndarray,
                    mm: ModeModel, opt: EstimatorOptions, *, t_to_s: float | None = None) -> AmplitudeSeries:
    """The growth mode's amplitude on windows over [t_s[0], t_to_s] (default: the end)."""
    t, x = uniform(t_s, ring_radps)
    if t_to_s is not None:
        keep = t <= t_to_s
        t, x = t[keep], x[keep]
    ok = np.isfinite(v_mps)
    if t.size < 20 or not ok.any():
        return EMPTY_AMPLITUDE
    v_on_t = np.interp(t, np.asarray(v_t_s)[ok], np.asarray(v_mps)[ok])
    rows = _windows(t, x, v_on_t, mm, opt, 1.0)
    ratio = _frequency_ratio(rows) if rows.size else 1.0
    if abs(ratio - 1.0) >= 0.01:
        rows = _windows(t, x, v_on_t, mm, opt, ratio)
    if not rows.size:
        return EMPTY_AMPLITUDE
    v, amp = rows[:, 1], rows[:, 3]
    return AmplitudeSeries(rows[:, 0], v, amp, rows[:, 4], rows[:, 2], _linear_regime(v, amp, mm.radius_m, opt))


def _on_windows(t_s: np.ndarray, xs: list[np.ndarray], a: AmplitudeSeries, mm: ModeModel,
                opt: EstimatorOptions) -> tuple[np.ndarray, np.ndarray]:
    """(complex amplitude c0, the variance of each of its components), each (windows, signals), of
    the growth mode of signals ``xs`` sampled at ``t_s``, on the windows of ``a``: the same centres,
    frequencies and widths, truncated at the data's ends the same way, every signal in one fit per
    window; NaN where a window cannot be fitted."""
    t, y = uniform(t_s, xs[0])
    y = np.stack([y] + [uniform(t_s, x)[1] for x in xs[1:]], axis=1)
    c0, var = np.full((a.t_s.size, len(xs)), np.nan, complex), np.full((a.t_s.size, len(xs)), np.nan)
    if t.size < 20:
        return c0, var
    nyq = 0.5 / float(t[1] - t[0])
    for i, (c, f, v) in enumerate(zip(a.t_s, a.frequency_hz, a.v_mps, strict=True)):
        width = opt.periods / f
        lo, hi = max(float(t[0]), c - width / 2), min(float(t[-1]), c + width / 2)
        m = (t >= lo) & (t <= hi)
        res = _window_fit(t[m] - c, y[m], f, _resolvable(mm.frequencies(max(float(v), 0.0))[1:], f, hi - lo, nyq))
        if res is not None:
            c0[i], var[i] = res[0], res[2]
    return c0, var


def amplitude_at(t_s: np.ndarray, x: np.ndarray, a: AmplitudeSeries, mm: ModeModel,
                 opt: EstimatorOptions) -> np.ndarray:
    """Another signal's growth-mode amplitude (the model's prediction) on the windows of ``a`` (NaN
    where a window cannot be fitted), so that measured and predicted amplitudes compare window by window."""
    return np.abs(_on_windows(t_s, [x], a, mm, opt)[0][:, 0])


def with_hub(t_s: np.ndarray, ring_radps: np.ndarray, hub_radps: np.ndarray, a: AmplitudeSeries, mm: ModeModel,
             opt: EstimatorOptions) -> AmplitudeSeries | None:
    """The ring's amplitude on the windows of ``a`` with the hub speed's evidence combined in, where
    the hub carries the same mode; None where it does not.

    On each window both signals' complex amplitudes are fitted; the hub's is brought to the ring's
    scale by k(v) = q rho(v) e^{i phi}: rho(v) = |u_w/u_r|, the model's mode shape (**assumption**:
    it changes by about 2 % over a test's speeds for the sample tires), q and phi the data's own
    (median over the windows where both stand 4 se out of the noise: the hub sensor's gain, filter and
    latency at the mode's nearly constant frequency). The two are averaged with weights 1/variance
    (the noise of each window's own residuals), so the misfit the estimator allows each window
    (``misfit_floor``), which both signals share, is counted once. The hub carries the mode where
    ``hub_min_windows`` such windows have q within ``hub_ratio_factor`` of 1 and a steady ratio
    (median absolute deviation of ln|k| and of phi under ``hub_ratio_mad``): a toothed hub at rest, a
    filtered or swapped channel, a rigid suspension do not."""
    rho = mm.hub_ratio(a.v_mps)
    if rho is None or not a.t_s.size:
        return None
    c0, var = _on_windows(t_s, [ring_radps, hub_radps], a, mm, opt)
    (cr, ch), (vr, vh) = c0.T, var.T
    ok = np.isfinite(cr) & np.isfinite(ch) & (vr > 0) & (vh > 0) & np.isfinite(rho) & (rho > 0)
    strong = ok & a.used & (np.abs(cr) >= 4 * np.sqrt(vr)) & (np.abs(ch) >= 4 * np.sqrt(vh))
    if strong.sum() < opt.hub_min_windows:
        return None
    z = ch[strong] / cr[strong] / rho[strong]
    ln_q, phi = float(np.median(np.log(np.abs(z)))), float(np.angle(np.sum(z / np.abs(z))))
    spread = max(float(np.median(np.abs(np.log(np.abs(z)) - ln_q))),
                 float(np.median(np.abs(np.angle(z * np.exp(-1j * phi))))))
    if abs(ln_q) > np.log(opt.hub_ratio_factor) or spread > opt.hub_ratio_mad:
        return None
    k = np.exp(ln_q + 1j * phi) * np.where(ok, rho, 1.0)
    wr = np.where(ok, 1.0 / np.where(ok, vr, 1.0), 0.0)
    wh = np.where(ok, np.abs(k) ** 2 / np.where(ok, vh, 1.0), 0.0)
    both = np.where(ok, (wr * cr + wh * ch / k) / np.where(ok, wr + wh, 1.0), np.nan)
    amp = np.where(ok, np.abs(both), a.amplitude_radps)
    se = np.where(ok, 1.0 / np.sqrt(np.where(ok, wr + wh, 1.0)), a.amplitude_se_radps)
    return AmplitudeSeries(a.t_s, a.v_mps, amp, se, a.frequency_hz, a.used)
