"""Linear stability at a frozen drum speed: equilibrium, Jacobian, growth rate, frequency.

This is the plain reference path (numpy eigenvalues, one speed at a time or a small batch);
``bifurcation`` has the compiled path for sweeps and is tested against this one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernel as k
from .params import Rig, Tire
from .system import pack


def n_states(p: np.ndarray) -> int:
    return 5 if p[k.SUSP] == k.SUSP_COMPLIANT else 3


def equilibrium_state(v_mps: float, p: np.ndarray, tab) -> np.ndarray:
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
    n = n_states(pf)
    return jac[:n, :n]


@dataclass(frozen=True)
class GrowthRate:
    v_mps: np.ndarray
    sigma_per_s: np.ndarray  # max Re(lambda)
    frequency_hz: np.ndarray  # |Im(lambda)| / 2 pi of that eigenvalue


def growth_rate_packed(v_mps, p: np.ndarray, tab) -> GrowthRate:
    v = np.atleast_1d(np.asarray(v_mps, float))
    jacs = np.stack([frozen_jacobian(x, p, tab) for x in v])
    lam = np.linalg.eigvals(jacs)
    i = np.argmax(lam.real, axis=1)
    top = lam[np.arange(v.size), i]
    return GrowthRate(v, top.real, np.abs(top.imag) / (2 * np.pi))


def growth_rate(tire: Tire, rig: Rig, v_mps, *, model: int | None = None, normal_load_n: float | None = None) -> GrowthRate:
    """sigma(v) and the oscillation frequency for a tire on a rig, at each speed in ``v_mps``."""
    p, tab = pack(tire, rig, model=model, normal_load_n=normal_load_n)
    return growth_rate_packed(v_mps, p, tab)


def quasi_static_margin(tire: Tire, rig: Rig, v_mps, *, normal_load_n: float | None = None):
    """Paper eqs 16-19: -g'(v) R^2 F_z - C_T; the rigid-suspension ring is unstable where > 0."""
    v = np.asarray(v_mps, float)
    fz = rig.normal_load_n if normal_load_n is None else normal_load_n
    dg = k.dg_dv(v, tire.mu_s, tire.mu_c, tire.vs_mps, tire.alpha)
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
