"""From parameter dataclasses to the kernel's parameter vector and tables."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import kernel as k
from .errors import ArgumentError, ParameterError
from .params import Rig, Tire, check_value

# One table of the models: number of states -> the kernel's suspension code. A rig's file names
# its suspension (params.SUSPENSIONS: "rigid" -> 3, "compliant" -> 5); the kernel reads the code
# (kernel.n_states turns it back into 3 or 5 inside compiled code).
MODELS = {3: k.SUSP_RIGID, 5: k.SUSP_COMPLIANT}
DRUM_MODES = {"frozen": k.DRUM_FROZEN, "coupled": k.DRUM_COUPLED, "driven": k.DRUM_DRIVEN}
_EMPTY = np.zeros(0)


@dataclass(frozen=True)
class KernelParameter:
    """A Tire or Rig field and where it goes in the kernel's parameter vector."""

    name: str
    index: int
    owner: str  # "tire" or "rig"


# The one table that packing, sweeping and validation read: a new kernel parameter is one row.
KERNEL_PARAMETERS = tuple(KernelParameter(n, i, o) for n, i, o in (
    ("radius_m", k.R, "tire"), ("jr_kgm2", k.JR, "tire"), ("ct_nms_per_rad", k.CT, "tire"),
    ("kt_nm_per_rad", k.KT, "tire"), ("sigma0_per_m", k.S0, "tire"), ("sigma1_s_per_m", k.S1, "tire"),
    ("sigma2_s_per_m", k.S2, "tire"), ("mu_s", k.MUS, "tire"), ("mu_c", k.MUC, "tire"), ("vs_mps", k.VS, "tire"),
    ("alpha", k.ALPHA, "tire"), ("kappa_per_m", k.KAPPA, "tire"),
    ("jw_kgm2", k.JW, "rig"), ("kst_nm_per_rad", k.KST, "rig"), ("cst_nms_per_rad", k.CST, "rig"),
    ("normal_load_n", k.FZ, "rig"), ("drum_mass_kg", k.M, "rig"),
))
KERNEL_INDEX = {kp.name: kp.index for kp in KERNEL_PARAMETERS}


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
    for kp in KERNEL_PARAMETERS:
        value = getattr(tire if kp.owner == "tire" else rig, kp.name)
        p[kp.index] = np.nan if value is None else value  # K_T of a tire with a table: the table
    if normal_load_n is not None:
        p[k.FZ] = normal_load_n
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


# --- parameter overrides by name (used by sweeps and by identification) ---------------------


def with_value(tire: Tire, rig: Rig, name: str, value: float) -> tuple[Tire, Rig]:
    """Return (tire, rig) with one named parameter replaced.

    ``kt_nm_per_rad`` on a tire with a table replaces the table by that constant stiffness.
    """
    known = KERNEL_INDEX  # what the kernel reads (patch_length_m enters only through kappa_per_m)
    if name not in known:
        raise ParameterError("<sweep>", name, f"not a parameter the model reads (known: {', '.join(sorted(known))})")
    value = check_value("<sweep>", name, value)
    if KERNEL_PARAMETERS[list(known).index(name)].owner == "tire":
        extra = {"kt_table": None} if name == "kt_nm_per_rad" else {}
        return dataclasses.replace(tire, **{name: float(value)}, **extra), rig
    return tire, dataclasses.replace(rig, **{name: float(value)})
