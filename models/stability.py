"""Linear stability at a frozen drum speed: equilibrium, Jacobian, growth rate, frequency.

This is the plain reference path (numpy eigenvalues, one speed at a time or a small batch);
``bifurcation`` has the compiled path for sweeps and is tested against this one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernel as k
from .errors import UnsolvableModelError
from .params import Rig, Tire
from .system import pack


def equilibrium_state(v_mps: float, p: np.ndarray, tab) -> np.ndarray:
    """The model's equilibrium state vector at drum speed ``v_mps`` (packed parameters ``p``, table ``tab``)."""
    y = np.zeros(k.NY)
    k.equilibrium(float(v_mps), p, tab, y)
    return y


def frozen_jacobian(v_mps: float, p: np.ndarray, tab) -> np.ndarray:
    """The n x n Jacobian (n = 3 or 5) at the equilibrium for drum speed v (drum frozen)."""
    pf = p.copy()
    pf[k.DRUM] = k.DRUM_FROZEN
    y = equilibrium_state(v_mps, pf, tab)
    jac = np.zeros((k.NY, k.NY))
    k.jacobian(0.0, y, pf, tab, jac)
    n = k.n_states(pf)
    return jac[:n, :n]


@dataclass(frozen=True)
class GrowthRate:
    """At each drum speed ``v_mps``: the growth rate sigma (1/s, the largest eigenvalue's real part)
    and that eigenvalue's frequency (Hz)."""
    v_mps: np.ndarray
    sigma_per_s: np.ndarray  # max Re(lambda)
    frequency_hz: np.ndarray  # |Im(lambda)| / 2 pi of that eigenvalue


def eigenvalues(jacs: np.ndarray, v_mps: np.ndarray) -> np.ndarray:
    """The eigenvalues of each Jacobian (stacked); ``UnsolvableModelError`` where one is not finite
    or numpy's iteration does not converge (parameters far outside a tire's: docs/model.md)."""
    finite = np.isfinite(jacs).all(axis=(-2, -1))
    if not finite.all():
        at = float(np.atleast_1d(v_mps)[np.flatnonzero(~np.atleast_1d(finite))[0]])
        raise UnsolvableModelError(f"the model's Jacobian is not finite at v = {at:g} m/s: check the tire and rig "
                                   "parameters (docs/model.md, 'Plausible parameter values')")
    try:
        lam = np.linalg.eigvals(jacs)
    except np.linalg.LinAlgError as exc:
        raise UnsolvableModelError(f"the model's eigenvalues do not converge ({exc}): check the tire and rig "
                                   "parameters (docs/model.md, 'Plausible parameter values')") from None
    if not np.isfinite(lam).all():
        raise UnsolvableModelError("the model's eigenvalues are not finite: check the tire and rig parameters")
    return lam


def growth_rate_packed(v_mps, p: np.ndarray, tab) -> GrowthRate:
    """The largest real part of the frozen Jacobian's eigenvalues (``sigma_per_s``) and that
    mode's frequency (Hz) at each speed of ``v_mps`` (packed parameters): a ``GrowthRate``."""
    v = np.atleast_1d(np.asarray(v_mps, float))
    jacs = np.stack([frozen_jacobian(x, p, tab) for x in v])
    lam = eigenvalues(jacs, v)
    i = np.argmax(lam.real, axis=1)
    top = lam[np.arange(v.size), i]
    return GrowthRate(v, top.real, np.abs(top.imag) / (2 * np.pi))


def growth_rate(tire: Tire, rig: Rig, v_mps, *, model: int | None = None, normal_load_n: float | None = None) -> GrowthRate:
    """sigma(v) and the oscillation frequency for a tire on a rig, at each speed in ``v_mps``."""
    p, tab = pack(tire, rig, model=model, normal_load_n=normal_load_n)
    return growth_rate_packed(v_mps, p, tab)


def hub_over_ring(tire: Tire, rig: Rig, v_mps: float, *, model: int | None = None,
                  normal_load_n: float | None = None) -> float:
    """|omega_w| / |omega_r| in the growth mode's eigenvector at drum speed ``v_mps``: how much the
    hub moves when the ring oscillates in that mode (0 on a rigid suspension, whose hub is held)."""
    p, tab = pack(tire, rig, model=model, normal_load_n=normal_load_n)
    jac = frozen_jacobian(float(v_mps), p, tab)
    if jac.shape[0] < 5:
        return 0.0
    lam, vec = np.linalg.eig(jac)
    osc = np.abs(lam.imag) > 1e-9
    if not osc.any():
        return float("nan")
    i = int(np.flatnonzero(osc)[np.argmax(lam.real[osc])])
    ring = abs(vec[k.W_R, i])
    return float(abs(vec[k.W_W, i]) / ring) if ring > 0 else float("inf")


def quasi_static_margin(tire: Tire, rig: Rig, v_mps, *, normal_load_n: float | None = None):
    """Paper eqs 16-19: -g'(v) R^2 F_z - C_T; the rigid-suspension ring is unstable where > 0."""
    v = np.asarray(v_mps, float)
    fz = rig.normal_load_n if normal_load_n is None else normal_load_n
    # a speed as a float, not a 0-d array: the kernel's compiled signatures are float64 and 1-d arrays
    dg = k.dg_dv(v if v.ndim else float(v), tire.mu_s, tire.mu_c, tire.vs_mps, tire.alpha)
    return -dg * tire.radius_m**2 * fz - tire.ct_nms_per_rad


def tangent_kt_at(tire: Tire, rig: Rig, v_mps: float, *, normal_load_n: float | None = None) -> float:
    """The sidewall's tangent stiffness [Nm/rad] at the locked equilibrium at drum speed v: what a
    linear-K_T tire would need to behave alike there (for a linear tire, its K_T)."""
    if tire.kt_table is None:
        return float(tire.kt_nm_per_rad)
    p, tab = pack(tire, rig, normal_load_n=normal_load_n)
    y = equilibrium_state(float(v_mps), p, tab)
    _, kt = k.sidewall(float(y[k.TH_R] - y[k.TH_W]), p[k.KT], tab[0], tab[1], tab[2])
    return float(kt)


def mode_frequencies_packed(v_mps, p: np.ndarray, tab) -> np.ndarray:
    """(n speeds, n states // 2) frequencies [Hz] of the oscillatory modes at each speed, the
    growth-rate mode (max Re lambda, the one ``growth_rate`` reports) first, the others after
    it by decreasing Re lambda; NaN where a speed has fewer oscillatory modes."""
    v = np.atleast_1d(np.asarray(v_mps, float))
    n = k.n_states(p)
    out = np.full((v.size, n // 2), np.nan)
    for i, x in enumerate(v):
        lam = eigenvalues(frozen_jacobian(float(x), p, tab), x)
        top = lam[np.argmax(lam.real)]
        osc = lam[lam.imag > 1e-9]
        osc = osc[np.argsort(-osc.real)]
        freqs = [abs(top.imag)] + [z.imag for z in osc if not np.isclose(z, top) and not np.isclose(z, np.conj(top))]
        freqs = np.asarray(freqs[: n // 2]) / (2 * np.pi)
        out[i, : freqs.size] = freqs
    return out



def abs_term_matrix(v_mps: float, p: np.ndarray, tab) -> np.ndarray:
    """dJ/ds: how the frozen Jacobian changes when the derivative of the LuGre term's |omega_r| is
    s instead of 0 (docs/model.md linearises it with 0, right for an oscillation about omega_r = 0;
    a ring that also drifts at omega_bar sees a first-harmonic slope N(omega_bar / A), see
    ``abs_describing_function``). The term is -kappa R |omega_r| z in zdot, and mu carries sigma1 zdot."""
    y = equilibrium_state(v_mps, p, tab)
    n = k.n_states(p)
    d = -p[k.KAPPA] * p[k.R] * y[k.Z]
    dj = np.zeros((n, n))
    dj[k.Z, k.W_R] = d
    dj[k.W_R, k.W_R] = p[k.FZ] * p[k.R] * p[k.S1] * d / p[k.JR]
    return dj


def abs_describing_function(ratio):
    """First-harmonic gain of |x| for x = c + A sin(wt), as a function of c / A: (2/pi)(asin r +
    r sqrt(1 - r^2)) for |r| < 1, sign(r) beyond (the offset never lets x change sign)."""
    r = np.clip(np.asarray(ratio, float), -1.0, 1.0)
    return (2 / np.pi) * (np.arcsin(r) + r * np.sqrt(1 - r * r))


def abs_slope_sensitivity_packed(v_mps, p: np.ndarray, tab, *, ds: float = 1e-3) -> np.ndarray:
    """d sigma / d s [1/s] at each speed: the growth-rate mode's change per unit slope s of the
    |omega_r| term (central difference of the eigenvalue nearest the growth mode)."""
    v = np.atleast_1d(np.asarray(v_mps, float))
    out = np.full(v.size, np.nan)
    for i, x in enumerate(v):
        jac = frozen_jacobian(float(x), p, tab)
        lam = eigenvalues(jac, x)
        top = lam[np.argmax(lam.real)]
        dj = abs_term_matrix(float(x), p, tab)
        lp = np.linalg.eigvals(jac + ds * dj)
        lm = np.linalg.eigvals(jac - ds * dj)
        out[i] = (lp[np.argmin(np.abs(lp - top))].real - lm[np.argmin(np.abs(lm - top))].real) / (2 * ds)
    return out


def ring_equilibrium_slope_packed(v_mps, p: np.ndarray, tab, *, dv: float = 1e-3) -> np.ndarray:
    """d theta_r* / dv [rad per m/s]: on a drum decelerating at v_dot the locked ring drifts at
    omega_bar = (d theta_r* / dv) v_dot (sidewall and suspension wind up as mu(v) rises)."""
    v = np.atleast_1d(np.asarray(v_mps, float))
    return np.array([(equilibrium_state(x + dv, p, tab)[k.TH_R] - equilibrium_state(max(x - dv, 1e-6), p, tab)[k.TH_R])
                     / (x + dv - max(x - dv, 1e-6)) for x in v])
