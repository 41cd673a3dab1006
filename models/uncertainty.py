"""The uncertainty of the model's v* that comes from the tire's fitted parameters.

A fitted tire file carries the covariance of its fitted values (``[uncertainty]``, written by
``rigreplay fit``; ``params.ParameterCovariance``). v*'s standard deviation from it is the
delta method: the gradient of v* with respect to each of those parameters by central finite
differences (relative step ``rel_step``), sd = sqrt(g' C g). Linear in the parameters over
their spread: the fitted sds are ~1 %, where v*(parameter) is smooth except at a fold of
the sigma(v) curve, where the gradient is reported as infinite (NaN sd).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .params import Rig, Tire


def scaled_stiffness(tire: Tire, factor: float) -> Tire:
    """The tire with its sidewall stiffness law multiplied by ``factor`` (constant K_T or every
    tangent of the table)."""
    if factor == 1.0:
        return tire
    if tire.kt_table is None:
        return dataclasses.replace(tire, kt_nm_per_rad=float(tire.kt_nm_per_rad) * factor)
    tab = tire.kt_table
    return dataclasses.replace(tire, kt_table=dataclasses.replace(
        tab, tangent_nm_per_rad=tuple(float(x) * factor for x in tab.tangent_nm_per_rad)))


def perturbed(tire: Tire, key: str, delta: float) -> Tire:
    """The tire with parameter ``key`` (a tire file key, or ``kt_factor``) moved by ``delta``."""
    if key == "kt_factor":
        return scaled_stiffness(tire, 1.0 + delta)
    return dataclasses.replace(tire, **{key: float(getattr(tire, key)) + delta})


def v_star_sd_from_parameters(tire: Tire, rig: Rig, v_star_mps: float | None, *, model: int | None = None,
                              normal_load_n: float | None = None, rel_step: float = 2e-3) -> float | None:
    """The standard deviation of v* [m/s] from the tire's parameter covariance; None when the
    tire carries none or there is no v*."""
    from .bifurcation import crossings

    unc = tire.uncertainty
    if unc is None or v_star_mps is None:
        return None
    grad = []
    for key in unc.parameters:
        nominal = 1.0 if key == "kt_factor" else float(getattr(tire, key))
        h = rel_step * max(abs(nominal), 1e-6)
        vs = [crossings(perturbed(tire, key, s * h), rig, model=model, normal_load_n=normal_load_n).v_star_mps
              for s in (1, -1)]
        if any(v is None for v in vs):
            return float("nan")
        grad.append((vs[0] - vs[1]) / (2 * h))
    g = np.array(grad)
    var = float(g @ unc.matrix() @ g)
    return math.sqrt(max(var, 0.0))


def ct_friction_gradient(tire: Tire, rig: Rig, v_mps: float, normal_load_n: float, keys: tuple[str, ...]) -> np.ndarray:
    """dC_T/d(parameter) at a fixed growth rate, per tire key (``mu_s``, ``mu_c``, ...): a fit of
    C_T to an oscillation's decay fixes C_T together with the damping of the friction's slope
    (F_z R^2 dmu/dv: negative on the Stribeck curve, larger than C_T itself on the paper's tires),
    so an error in mu_s - mu_c moves the fitted C_T by this much. By finite differences of the
    model's growth rate sigma(v) at ``v_mps`` (the implicit function theorem)."""
    from .stability import growth_rate

    def sigma(t: Tire) -> float:
        return float(growth_rate(t, rig, [v_mps], normal_load_n=normal_load_n).sigma_per_s[0])

    s0 = sigma(tire)
    h_ct = 0.01 * tire.ct_nms_per_rad
    ds_dct = (sigma(dataclasses.replace(tire, ct_nms_per_rad=tire.ct_nms_per_rad + h_ct)) - s0) / h_ct
    out = []
    for key in keys:
        h = 1e-3 * max(abs(float(getattr(tire, key))), 1e-3)
        ds = (sigma(perturbed(tire, key, h)) - s0) / h
        out.append(-ds / ds_dct if ds_dct != 0 else 0.0)
    return np.array(out)
