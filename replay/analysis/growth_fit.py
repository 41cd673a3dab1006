"""Step 2 of the estimate: one fit of the log-amplitude over the whole event,

    ln A(t) = c + integral of sigma(v(tau)) d tau  [+ the drift term below],

with sigma(v) from a small family of smooth shapes chosen by BIC: polynomials of degree 0-3
in ln v, and (``model_shape``) the model's own sigma(v) with a free offset and scale (and tilt).
Describing-function terms (``amplitude_terms``). A large oscillation does not grow at the
small-signal sigma(v): the kappa R |omega_r| z term damps the bristles in proportion to the
amplitude (its first harmonic, 8/(3 pi) A), the friction curve's curvature acts at A^2. The
fit may add sum gamma_k A(t)^k to the integrand (k = 1, 2; A(t) from the fit itself, three
passes), chosen by BIC like the shapes; sigma(v), the quantity reported and the one v* is
read from, is then the growth rate taken to zero amplitude: from the data alone, no tire-file
parameter in it, at any amplitude the windows resolve.
The measured drum speed is inside the integral, so the decay above v* and the regrowth below it
are tied together, even across a stretch where the mode is hidden in the noise. The noise
floor is part of the model, E[A_hat^2] = A^2 + 2 se^2 (the amplitude of a sinusoid fitted to
noise), so windows where the mode is buried count for what they say: that it is small.
Windows overlap (each sample is in 1/step_fraction of them): the BIC and the covariance count
that many fewer independent windows.

Drift term (``drift_correction``). docs/model.md linearises the LuGre term kappa R |omega_r| z with
derivative 0: right for an oscillation about omega_r = 0. On a decelerating drum the locked
ring also drifts, omega_bar = (d theta_r*/dv) dv/dt, as the sidewall and the suspension wind up
with mu(v); an oscillation of amplitude A then sees the first-harmonic slope
s = N(omega_bar / A) of |omega_r| (N: the describing function of |x|), and grows at
sigma(v) + s d sigma/ds instead of sigma(v). For small oscillations (A ~ omega_bar, a few
hundredths of a rad/s) this moves the amplitude's minimum by up to 0.4 m/s below v*. The term
is computed from the model's equilibrium and eigenvalues (``ModeModel``) with A from the fit
itself (three passes); sigma(v), the quantity reported, is the derivative-0 growth rate of
docs/model.md.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...models.stability import abs_describing_function

from .mode_model import ModeModel
from .oscillation import AmplitudeSeries, GrowthSeries, EstimatorOptions


@dataclass(frozen=True)
class Basis:
    """sigma(v) = sum_j beta_j phi_j(v): powers 0..degree of u = (ln v - mu) / scale and, with
    ``shape_v_mps``, the model's sigma(v) (tabulated) as one more function."""
    name: str
    degree: int
    mu: float
    scale: float
    shape_v_mps: np.ndarray | None = None
    shape_sigma_per_s: np.ndarray | None = None

    def __call__(self, v_mps) -> np.ndarray:
        v = np.maximum(np.asarray(v_mps, float), 1e-3)
        u = (np.log(v) - self.mu) / self.scale
        cols = [u ** j for j in range(self.degree + 1)]
        if self.shape_v_mps is not None:
            cols.append(np.interp(v, self.shape_v_mps, self.shape_sigma_per_s))
        return np.stack(cols, axis=-1)


@dataclass(frozen=True)
class GrowthFit:
    """The fit of ln A over one event (``fit_growth``): coefficients and their covariance, the basis
    sigma(v) is spanned by, the fitted ln A and standardised residuals at the windows it used."""
    coef: np.ndarray  # [c, beta..., gamma...] of ln A = c + int sum beta_j phi_j(v) + sum gamma_k A^k dt (+ drift)
    cov: np.ndarray  # of coef, scaled by the residuals' chi-square and the windows' overlap
    basis: Basis
    ln_amplitude: np.ndarray  # fitted ln A at the windows in ``mask``
    chi2_red: float
    mask: np.ndarray  # bool over the amplitude series: the windows this fit used
    residual_sd: np.ndarray  # (ln A_hat - fit) / its sd, at those windows
    amplitude_powers: tuple[int, ...] = ()  # the describing-function terms gamma_k A^k the fit carries
    amplitude_model: bool = False  # the model's amplitude term (passage.py) taken off the log-amplitude
    # every shape fitted to the same windows (this one included) with its BIC: what the shape's own
    # uncertainty is read from (vstar.py: v* averaged over them, its spread inside the interval)
    candidates: tuple[tuple[float, "GrowthFit"], ...] = ()

    @property
    def n_basis(self) -> int:
        """How many of ``coef`` are sigma(v)'s (the constant and the amplitude terms left out)."""
        return self.coef.size - 1 - len(self.amplitude_powers)

    def sigma(self, v_mps) -> tuple[np.ndarray, np.ndarray]:
        """sigma(v) [1/s] at zero amplitude (the amplitude terms left out) and its standard error."""
        phi = self.basis(v_mps)
        nb = self.n_basis
        c = self.cov[1:1 + nb, 1:1 + nb]
        return phi @ self.coef[1:1 + nb], np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", phi, c, phi), 0.0))

    def amplitude_term(self, a_radps) -> np.ndarray:
        """sigma(v, A) - sigma(v, 0): what the oscillation's own size adds to its growth rate [1/s]."""
        a = np.asarray(a_radps, float)
        gam = self.coef[1 + self.n_basis:]
        return sum((g * a ** k for g, k in zip(gam, self.amplitude_powers, strict=True)), np.zeros(a.shape))


@dataclass(frozen=True)
class _Grid:
    """The drum speed on a uniform 1 ms grid over the windows, and the drift term's inputs."""
    t_s: np.ndarray
    v_mps: np.ndarray
    drift_radps: np.ndarray  # omega_bar
    dsigma_dslope_per_s: np.ndarray
    rate_per_s: np.ndarray | None = None  # the passage's rate term, v-dot times its bracket (passage.py)
    gamma_per_s_per_radps: np.ndarray | None = None  # its amplitude term's gamma(v)


def _grid(a: AmplitudeSeries, t_s, v_mps, mm: ModeModel | None) -> _Grid:
    from scipy import signal
    t_s, v_mps = np.asarray(t_s, float), np.asarray(v_mps, float)
    ok = np.isfinite(v_mps)
    tt = np.arange(a.t_s[0], a.t_s[-1] + 1e-3, 1e-3)
    vv = np.interp(tt, t_s[ok], v_mps[ok])
    if mm is None:
        return _Grid(tt, vv, np.zeros(tt.size), np.zeros(tt.size))
    # dv/dt from the measured drum speed: a quadratic Savitzky-Golay slope over 0.1 s
    n = min(101, tt.size - (1 - tt.size % 2))
    vdot = signal.savgol_filter(vv, n, 2, deriv=1, delta=1e-3) if n >= 5 else np.gradient(vv, tt)
    return _Grid(tt, vv, mm.ring_drift(vv) * vdot, mm.dsigma_dslope(vv), mm.rate(vv) * vdot, mm.gamma(vv))


def _cumulative(g: _Grid, f: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(g.t_s))])
    return np.interp(at_s, g.t_s, cum)


def _drift_offset(g: _Grid, t_k: np.ndarray, ln_a_k: np.ndarray, *, passage: bool = False,
                  amplitude: bool = False) -> np.ndarray:
    """int s(t) d sigma/ds dt at the windows, s = N(omega_bar / A) with A from the fit; with
    ``passage``, also the test's rate term (passage.py), int v-dot r(v) dt, and with ``amplitude``
    the model's amplitude term, int gamma(v) A dt."""
    a = np.exp(np.interp(g.t_s, t_k, ln_a_k))
    f = abs_describing_function(g.drift_radps / np.maximum(a, 1e-12)) * g.dsigma_dslope_per_s
    if passage and g.rate_per_s is not None:
        f = f + g.rate_per_s + (g.gamma_per_s_per_radps * a if amplitude else 0.0)
    return _cumulative(g, f, t_k)


def _fit_floor(X, y, s2, offset, opt: EstimatorOptions):
    """Weighted least squares of ln A_hat = 0.5 ln(exp(2 (X b + offset)) + 2 se^2), weights from
    the fit (var ln A_hat ~ se^2 / (A^2 + se^2) + misfit^2), soft-L1 against stray windows.
    Returns coef, covariance, chi2, ln A, standardised residuals; None when it does not converge."""
    from scipy import optimize

    strong = y > np.log(3.0 * np.sqrt(s2))  # where ln A_hat ~ ln A: the start
    use = strong if strong.sum() >= X.shape[1] + 1 else np.ones(y.size, bool)
    b, *_ = np.linalg.lstsq(X[use], (y - offset)[use], rcond=None)

    def model(bb):
        e2 = np.exp(2 * np.clip(X @ bb + offset, -60.0, 60.0))
        return e2, 0.5 * np.log(e2 + 2 * s2)

    for _ in range(4):
        e2, _ = model(b)
        sd = np.sqrt(s2 / (e2 + s2) + opt.misfit_floor ** 2)

        def res(bb, sd=sd):
            return (y - model(bb)[1]) / sd

        def jac(bb, sd=sd):
            e2b, _ = model(bb)
            return -(e2b / (e2b + 2 * s2))[:, None] * X / sd[:, None]

        try:
            r = optimize.least_squares(res, b, jac=jac, method="trf", loss="soft_l1", f_scale=3.0, max_nfev=200)
            cov = np.linalg.inv(r.jac.T @ r.jac)
        except (ValueError, np.linalg.LinAlgError):
            return None
        b = r.x
    ln_a = X @ b + offset
    if np.max(ln_a) > np.max(y) + np.log(10.0):  # ten times the largest amplitude seen: the fit ran off
        return None
    resid = res(b)
    return b, cov, float(resid @ resid), ln_a, resid


def _bases(mu: float, scale: float, max_deg: int, shape) -> list[Basis]:
    out = [Basis(f"a polynomial of degree {d} in ln v", d, mu, scale) for d in range(max_deg + 1)]
    if shape is not None:
        vs, ss = shape
        out += [Basis("the model's sigma(v) with an offset and a scale", 0, mu, scale, vs, ss),
                Basis("the model's sigma(v) with an offset, a scale and a tilt", 1, mu, scale, vs, ss)][: max(1, max_deg)]
    return out


def _fit_mask(a: AmplitudeSeries, u_: np.ndarray, t_s, v_mps, opt: EstimatorOptions,
              mm: ModeModel | None) -> GrowthFit | None:
    # the mode must stand clearly out of the noise somewhere (pure noise reaches 4 se in about
    # 1 window of 3000: exp(-8) for the amplitude of two Gaussian components)
    if u_.sum() < 5 or np.sum(u_ & (a.amplitude_radps >= 4.0 * a.amplitude_se_radps)) < 3:
        return None
    sub = a.subset(u_)
    lv = np.log(sub.v_mps)
    mu, scale = float(0.5 * (lv.max() + lv.min())), float(max(0.5 * (lv.max() - lv.min()), 0.05))
    span = float(sub.v_mps.max() - sub.v_mps.min())
    n_eff = max(2.0, u_.sum() * min(1.0, opt.step_fraction))
    max_deg = min(opt.max_degree, 1 if span < 1.5 else 2 if span < 3.0 else 3, max(0, int(u_.sum()) // 4 - 1))
    shape = None
    if mm is not None and opt.model_shape:
        vs = np.linspace(max(0.05, 0.5 * opt.v_min_mps), 1.05 * float(sub.v_mps.max()), 80)
        shape = (vs, mm.sigma(vs))
    g = _grid(sub, t_s, v_mps, mm if opt.drift_correction else None)
    y, s2 = np.log(sub.amplitude_radps), sub.amplitude_se_radps ** 2
    measured_a = np.sqrt(np.maximum(sub.amplitude_radps ** 2 - 2 * s2, 0.25 * s2))  # the floor taken off
    drift = mm is not None and opt.drift_correction

    def one(basis: Basis, powers: tuple[int, ...], amplitude: bool = False):
        phi = basis(g.v_mps)
        cols = [_cumulative(g, phi[:, j], sub.t_s) for j in range(phi.shape[1])]
        ln_a_k = np.log(measured_a)
        offset = np.zeros(y.size)
        fit = None
        for _ in range(3 if drift or powers else 1):
            a_grid = np.exp(np.interp(g.t_s, sub.t_s, ln_a_k))
            X = np.c_[np.ones(y.size), np.stack(cols + [_cumulative(g, a_grid ** k, sub.t_s) for k in powers], axis=1)]
            fit = _fit_floor(X, y, s2, offset, opt)
            if fit is None:
                return None
            ln_a_k = fit[3]
            if drift:
                offset = _drift_offset(g, sub.t_s, ln_a_k, passage=opt.passage_terms, amplitude=amplitude)
        coef, cov, chi2, ln_a, resid = fit
        bic = chi2 * min(1.0, opt.step_fraction) + X.shape[1] * np.log(n_eff)
        chi2_red = chi2 / max(y.size - X.shape[1], 1)
        # overlapping windows: about 1/step_fraction times fewer independent ones
        cov = cov * max(1.0, chi2_red) / min(1.0, opt.step_fraction)
        return bic, GrowthFit(coef, cov, basis, ln_a, chi2_red, u_.copy(), resid, powers, amplitude)

    # each shape with and without the model's amplitude term (passage.py; the same parameters): the
    # data choose, by BIC, whether the tire file's |omega_r| nonlinearity describes their oscillation
    # (a friction law without it is not corrected for it)
    both = (False, True) if drift and opt.passage_terms and opt.passage_amplitude and mm.gamma_per_s_per_radps is not None \
        and np.any(mm.gamma_per_s_per_radps) else (False,)
    fits = [f for f in (one(b, (), amp) for b in _bases(mu, scale, max_deg, shape) for amp in both) if f is not None]
    if not fits:
        return None
    best = min(fits, key=lambda f: f[0])
    swing = (mm.radius_m * sub.amplitude_radps / np.maximum(sub.v_mps, 1e-6)).max() if mm is not None else 0.0
    # the describing-function terms, on the best shape, where the swing is a fair part of the slip speed
    # (a term in A of an oscillation of hundredths of a rad/s is not the oscillation's size acting)
    if opt.amplitude_terms and u_.sum() >= 12 and swing >= opt.amplitude_min_swing:
        def chi2(fit: GrowthFit) -> float:
            return fit.chi2_red * max(int(fit.mask.sum()) - fit.coef.size, 1)

        for powers in opt.amplitude_power_sets:
            f = one(best[1].basis, powers, best[1].amplitude_model)
            # the oscillation's size matters where the term takes a good part of the misfit away: the
            # windows' errors carry a misfit floor and their overlap, so its own standard error
            # understates what the data say; chi-square's drop is the test (measured on
            # bench/indep_sim.py's soft-bristle case: 7.5 -> 2.7; without the effect, <= 0.7)
            drop = chi2(best[1]) - chi2(f[1]) if f is not None else 0.0
            if drop >= opt.amplitude_min_dchi2 and drop >= 0.3 * chi2(best[1]):
                best = f
    if best[1].amplitude_powers:  # its BIC is not the shapes' (chosen by chi-square's drop): it stands alone
        return best[1]
    return dataclasses.replace(best[1], candidates=tuple(fits))


def fit_growth(a: AmplitudeSeries, t_s, v_mps, opt: EstimatorOptions, *, mm: ModeModel | None = None) -> GrowthFit | None:
    """The fit over the used windows. Windows the best fit leaves more than ``outlier_sd``
    standard deviations off (the lock's own shock in the first window, a sensor drop-out) are
    set aside, at most 10 % of them, and the fit is made again without them."""
    u_ = a.used & (a.amplitude_radps > 0) & (a.amplitude_se_radps > 0)
    fit = _fit_mask(a, u_, t_s, v_mps, opt, mm)
    if fit is None:
        return None
    z = np.zeros(a.t_s.size)
    z[fit.mask] = np.abs(fit.residual_sd)
    off = z > opt.outlier_sd
    if off.any() and off.sum() <= 0.1 * fit.mask.sum():
        return _fit_mask(a, u_ & ~off, t_s, v_mps, opt, mm) or fit
    return fit


def growth_series(a: AmplitudeSeries, fit: GrowthFit, opt: EstimatorOptions) -> GrowthSeries:
    """The fitted sigma(v) at every window's speed with its standard error."""
    keep = np.isfinite(a.v_mps) & (a.v_mps >= opt.v_min_mps)
    s, se = fit.sigma(a.v_mps[keep])
    return GrowthSeries(a.t_s[keep], a.v_mps[keep], s, se)
