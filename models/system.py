"""From parameter dataclasses to the kernel's parameter vector and tables."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernel as k
from .errors import ArgumentError
from .params import Rig, Tire

MODELS = {3: k.SUSP_RIGID, 5: k.SUSP_COMPLIANT}
DRUM_MODES = {"frozen": k.DRUM_FROZEN, "coupled": k.DRUM_COUPLED, "driven": k.DRUM_DRIVEN}
_EMPTY = np.zeros(0)


@dataclass(frozen=True)
class Drive:
    """Measured drum speed and load against time, for the ``driven`` drum mode."""

    t_s: np.ndarray
    dyno_speed_mps: np.ndarray
    normal_load_n: np.ndarray


def model_states(rig: Rig, model: int | None) -> int:
    """3 or 5: the model asked for, else the one the rig's suspension implies."""
    n = rig.model_states if model is None else int(model)
    if n not in MODELS:
        raise ArgumentError("model", f"must be 3 or 5, got {model!r}")
    return n


def pack(
    tire: Tire,
    rig: Rig,
    *,
    model: int | None = None,
    drum: str = "frozen",
    normal_load_n: float | None = None,
    drive: Drive | None = None,
) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """The kernel's ``(p, tab)`` for a tire on a rig."""
    if drum not in DRUM_MODES:
        raise ArgumentError("drum", f"must be one of {', '.join(DRUM_MODES)}, got {drum!r}")
    if drum == "driven" and drive is None:
        raise ArgumentError("drum", "'driven' needs a drive (measured speed and load)")
    p = np.zeros(k.NP)
    p[k.R] = tire.radius_m
    p[k.JR] = tire.jr_kgm2
    p[k.JW] = rig.jw_kgm2
    p[k.CT] = tire.ct_nms_per_rad
    p[k.KT] = tire.kt_nm_per_rad if tire.kt_table is None else np.nan
    p[k.KST] = rig.kst_nm_per_rad
    p[k.CST] = rig.cst_nms_per_rad
    p[k.S0] = tire.sigma0_per_m
    p[k.S1] = tire.sigma1_s_per_m
    p[k.S2] = tire.sigma2_s_per_m
    p[k.MUS] = tire.mu_s
    p[k.MUC] = tire.mu_c
    p[k.VS] = tire.vs_mps
    p[k.ALPHA] = tire.alpha
    p[k.KAPPA] = tire.kappa_per_m
    p[k.FZ] = rig.normal_load_n if normal_load_n is None else normal_load_n
    p[k.M] = rig.drum_mass_kg
    p[k.SUSP] = MODELS[model_states(rig, model)]
    p[k.DRUM] = DRUM_MODES[drum]
    if tire.kt_table is None:
        kx = kk = kT = _EMPTY
    else:
        kx = np.asarray(tire.kt_table.deflection_rad, float)
        kk = np.asarray(tire.kt_table.tangent_nm_per_rad, float)
        kT = k.cumulative_torque(kx, kk)
    if drive is None:
        dt = dv = dfz = _EMPTY
    else:
        dt = np.ascontiguousarray(drive.t_s, float)
        dv = np.ascontiguousarray(drive.dyno_speed_mps, float)
        dfz = np.ascontiguousarray(drive.normal_load_n, float)
        if dt.size < 2 or not np.all(np.diff(dt) > 0):
            raise ArgumentError("drive.t_s", "must be strictly increasing with at least 2 samples")
    return p, (kx, kk, kT, dt, dv, dfz)
