"""Step 3 of the estimate: v* and a status that says what the data show.

v* is the highest speed at which the fitted sigma(v) turns from negative (above) to positive
(below), provided the mode is observable (fitted amplitude >= ``snr_observable`` x its standard
error) somewhere below it: a turn the data never show the regrowth of is ``not_observable``.
Its 95 % interval comes from the fit's covariance by the delta method,
sd(v*) = se(sigma(v*)) / |d sigma/dv|, widened by ``model_error_mps`` in quadrature (what the
fit's shapes and the model's linearisation leave, measured on the matrix of
``bench/bench_vstar.py``). Without a turn: ``above`` (sigma > 0 at the first usable speed: v* is
at least the highest speed where sigma is significantly positive), ``not_observable`` (the mode
went into the noise before the floor), ``stable_above_floor`` (observed down to the floor), or
``below`` (observed down to a speed above the floor, where the data end: v* is at most the
lowest speed where sigma is significantly negative).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .growth_fit import GrowthFit
from .oscillation import AmplitudeSeries, EstimatorOptions, VStar
from .result import Status


# sigma "significantly" positive or negative: this many standard errors from 0 (the bounds' and the
# regrowth's test)
SIGNIFICANT_SE = 2.0


def _regrows(fit: GrowthFit, v_below: np.ndarray) -> bool:
    """Whether the fitted sigma is significantly positive at a window below a turn: the regrowth
    is seen, not only the decay's end. Without this a turn at the data's lowest speeds, which the
    fit's freedom there makes (a polynomial bending up over the last window or two), came and went
    as the data grew (a live estimate every 20 ms: v*, below, v* ...) and could be far off; with it
    the evidence for the turn only grows as the data go on down in speed."""
    if not v_below.size:
        return False
    s, se = fit.sigma(v_below)
    return bool(np.any(s - SIGNIFICANT_SE * se > 0))


def _sigma1(fit: GrowthFit, v: float) -> tuple[float, float]:
    s, se = fit.sigma(np.atleast_1d(float(v)))
    return float(s[0]), float(se[0])


def _turns(fit: GrowthFit, v_lo: float, v_hi: float) -> list[float]:
    """Speeds in [v_lo, v_hi] where the fitted sigma turns from < 0 (above) to > 0 (below), highest first."""
    from scipy import optimize
    grid = np.linspace(v_lo, v_hi, 600)[::-1]
    s, _ = fit.sigma(grid)
    return [float(optimize.brentq(lambda x: _sigma1(fit, x)[0], grid[i + 1], grid[i]))
            for i in np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))]


MIN_WEIGHT = 1e-3  # a shape with less BIC weight than this is not worth its turn's search


def averaged(fit: GrowthFit, r: float, sd: float, v_lo: float, v_hi: float) -> tuple[float, float, int]:
    """v* [m/s] and its sd over the candidate shapes of sigma(v) fitted to the same windows
    (``GrowthFit.candidates``), each weighted by exp(-BIC/2) (Buckland, Burnham & Augustine 1997):
    the mean of their turns nearest ``r`` (the chosen shape's, with sd ``sd``) and the
    unconditional variance sum w_k (sd_k^2 + (v_k - mean)^2), so that a change of shape the data
    cannot rule out is inside the interval, not a jump between seeds. A shape without a falling
    turn over ``v_lo``..``v_hi`` says nothing of where v* is and is left out (the weights of the
    others renormalised). Returns (v*, sd, how many shapes it averages)."""
    if len(fit.candidates) < 2:
        return r, sd, 1
    bic = np.array([b for b, _ in fit.candidates])
    w = np.exp(-0.5 * (bic - bic.min()))
    vals, sds, ws = [], [], []
    for wk, (_, f) in zip(w / w.sum(), fit.candidates, strict=True):
        if wk < MIN_WEIGHT:
            continue
        turns = _turns(f, v_lo, v_hi)
        if not turns:
            continue
        rk = min(turns, key=lambda x: abs(x - r))
        slope = (_sigma1(f, rk + 1e-3)[0] - _sigma1(f, rk - 1e-3)[0]) / 2e-3
        if not slope < 0:
            continue
        vals.append(rk)
        sds.append(_sigma1(f, rk)[1] / abs(slope))
        ws.append(wk)
    if len(vals) < 2:
        return r, sd, 1
    ws_, vals_, sds_ = np.asarray(ws) / np.sum(ws), np.asarray(vals), np.asarray(sds)
    mean = float(ws_ @ vals_)
    return mean, float(np.sqrt(ws_ @ (sds_ ** 2 + (vals_ - mean) ** 2))), len(vals)


def _no_fit(a: AmplitudeSeries, opt: EstimatorOptions) -> VStar:
    # (a window with no residual at all, a flat or toothed signal at rest: no amplitude to noise, 0)
    ok = a.used & (a.amplitude_se_radps > 0)
    snr = a.amplitude_radps[ok] / a.amplitude_se_radps[ok] if ok.any() else np.zeros(1)
    return VStar(None, None, f"{int(a.used.sum())} usable amplitude window(s) after lock, the mode out of the sensor "
                             f"noise in {int(np.sum(snr >= opt.snr_observable))}: too little to estimate a growth rate "
                             "from", Status.NOT_OBSERVABLE, amplitude_to_noise=float(np.max(snr)))


def v_star(a: AmplitudeSeries, fit: GrowthFit | None, opt: EstimatorOptions, *,
           log_ends_mid_event: bool = False) -> VStar:
    """The measured de-stabilizing speed from an event's amplitude series and its growth fit:
    a ``VStar`` with its ``Status`` (``result.Status``: measured with a 95 % interval, a bound above or
    below, not observable, stable above the floor, inconclusive) and the speed where there is one."""
    if fit is None:
        return _no_fit(a, opt)
    m = fit.mask
    v, amp, se = a.v_mps[m], a.amplitude_radps[m], a.amplitude_se_radps[m]
    # observable: the *fitted* amplitude stands out of the noise (single windows of pure noise
    # reach 3 se now and then; the fitted curve does not)
    obs = np.exp(fit.ln_amplitude) >= opt.snr_observable * se
    if not obs.any():
        return VStar(None, None, "the mode never stands out of the sensor noise", Status.NOT_OBSERVABLE,
                     amplitude_to_noise=float(np.max(amp / se)))
    v_hi, v_lo = float(v[obs].max()), float(v[obs].min())
    lost_anr = float(np.median(amp[v < v_lo] / se[v < v_lo])) if np.any(v < v_lo) else None
    unseen = None  # a turn whose regrowth the data do not show yet
    for r in _turns(fit, float(v.min()), float(v.max())):
        if not np.any(obs & (v < r)):
            return VStar(None, None, f"sigma turns positive near {r:.2f} m/s, but the mode is lost in the sensor "
                                     f"noise below {v_lo:.2f} m/s (amplitude/noise {lost_anr or 0:.1f} there) and is "
                                     "not seen to regrow", Status.NOT_OBSERVABLE, amplitude_to_noise=lost_anr)
        if not np.any(obs & (v > r)) and r > v_hi + 0.05:
            continue
        _, se_r = _sigma1(fit, r)
        slope = (_sigma1(fit, r + 1e-3)[0] - _sigma1(fit, r - 1e-3)[0]) / 2e-3
        if not slope < 0:
            continue
        if not _regrows(fit, v[obs & (v < r)]):
            unseen = r  # its regrowth is not significant (yet): no lower turn's is either
            break
        r, sd_fit, shapes = (averaged(fit, r, se_r / abs(slope), float(v.min()), float(v.max()))
                             if opt.shape_averaging else (r, se_r / abs(slope), 1))
        sd = float(np.hypot(sd_fit, opt.model_error_mps))
        over = f" (averaged over {shapes} shapes by their BIC weights)" if shapes > 1 else ""
        return checked_interval(VStar(r, (r - 1.96 * sd, r + 1.96 * sd),
                                      f"sigma(v), {fit.basis.name} fitted to the log-amplitude over "
                                      f"{v.max():.2f}-{v.min():.2f} m/s, crosses zero at {r:.2f} m/s (decaying above, "
                                      f"growing below){over}", Status.MEASURED), float(v.max() - v.min()))
    grid = np.linspace(v_lo, v_hi, 400)[::-1]
    s, sse = fit.sigma(grid)
    if unseen is not None:
        sig = s + SIGNIFICANT_SE * sse < 0
        bound = float(grid[sig][-1]) if sig.any() else v_hi
        return VStar(None, None, f"sigma turns positive near {unseen:.2f} m/s, but the regrowth below it is not "
                                 f"significant in the data (down to {v_lo:.2f} m/s): v* <= {bound:.2f} m/s",
                     Status.BELOW, bound_mps=bound)
    if _sigma1(fit, v_hi)[0] > 0:
        sig = s - SIGNIFICANT_SE * sse > 0
        bound = float(grid[sig][0]) if sig.any() else v_lo
        return VStar(None, None, f"sigma > 0 from the first usable speed ({v_hi:.2f} m/s) on: the oscillation grows "
                                 f"from the lock on, v* >= {bound:.2f} m/s (test from a higher speed to see it)",
                     Status.ABOVE, bound_mps=bound)
    if v_lo <= opt.floor_mps + 0.25 and not log_ends_mid_event:
        return VStar(None, None, f"sigma < 0 down to {v_lo:.2f} m/s: stable above the {opt.floor_mps:g} m/s floor",
                     Status.STABLE_ABOVE_FLOOR)
    if lost_anr is not None and v.min() < v_lo - 0.1:
        return VStar(None, None, f"the mode decays into the sensor noise at {v_lo:.2f} m/s (amplitude/noise "
                                 f"{lost_anr:.1f} below it) before it could turn: v* below that speed cannot be seen",
                     Status.NOT_OBSERVABLE, amplitude_to_noise=lost_anr)
    sig = s + SIGNIFICANT_SE * sse < 0
    bound = float(grid[sig][-1]) if sig.any() else v_hi
    return VStar(None, None, f"sigma < 0 down to the last usable speed, {v_lo:.2f} m/s: v* <= {bound:.2f} m/s",
                 Status.BELOW, bound_mps=bound)


def checked_interval(vs: VStar, span_mps: float) -> VStar:
    """A measured v*'s interval clipped to what is physical (a speed is >= 0); an interval wider
    than the speeds the event covers says the data do not place v*: ``inconclusive``."""
    if vs.status != Status.MEASURED or vs.ci_mps is None:
        return vs
    lo, hi = max(0.0, vs.ci_mps[0]), vs.ci_mps[1]
    if hi - lo > span_mps:
        return dataclasses.replace(vs, v_star_mps=None, ci_mps=None, status=Status.INCONCLUSIVE, bound_mps=None,
                                   reason=f"{vs.reason}; but its 95 % interval, {lo:.2f} to {hi:.2f} m/s, is wider "
                                          f"than the {span_mps:.2f} m/s the event covers: the data do not place v*")
    return dataclasses.replace(vs, ci_mps=(lo, hi))
