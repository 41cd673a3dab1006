"""The data behind the batch's figures, computed here (output code only draws them): for each
tire, the model's v*(K_T) on its rig at its mean measured load — the paper's Figure 4 curve,
with the measured points placed at their effective stiffness (``kt_effective_nm_per_rad``).
A tire with a stiffness table is swept as the linear-K_T tire with all other parameters equal."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KT_GRID_NM_PER_RAD = np.geomspace(2000.0, 80000.0, 60)


@dataclass(frozen=True)
class KtCurve:
    tire: str
    kt_nm_per_rad: np.ndarray
    v_star_mps: np.ndarray  # NaN where the model has no de-stabilizing speed
    normal_load_n: float | None


def kt_curves(frame) -> list[KtCurve]:
    """One curve per tire of the summary table whose first row names its tire and rig files."""
    import polars as pl

    from ..models import load_rig, load_tire, sweep

    out = []
    ok = frame.filter(pl.col("tire_file").is_not_null() & pl.col("rig_file").is_not_null())
    for tire_name in sorted(ok["tire"].drop_nulls().unique().to_list()):
        t = ok.filter(pl.col("tire") == tire_name)
        first = t.row(0, named=True)
        loads = t["normal_load_n"].drop_nulls()
        load = float(loads.mean()) if loads.len() else None
        tire, rig = load_tire(first["tire_file"]), load_rig(first["rig_file"])
        v = sweep(tire, rig, {"kt_nm_per_rad": KT_GRID_NM_PER_RAD}, normal_load_n=load).v_star_mps
        out.append(KtCurve(tire_name, KT_GRID_NM_PER_RAD, np.asarray(v, float), load))
    return out


KST_GRID_NM_PER_RAD = np.geomspace(1000.0, 100000.0, 28)
KT_PLANE_NM_PER_RAD = np.geomspace(2000.0, 80000.0, 28)


@dataclass(frozen=True)
class PlaneMark:
    file: str
    kt_nm_per_rad: float  # the event's effective stiffness
    kst_nm_per_rad: float  # its rig's suspension stiffness
    v_star_measured_mps: float | None


@dataclass(frozen=True)
class KtKstPlane:
    """The paper's Figure 5 for one tire: the model's v* over K_T x K_ST (rows K_T, columns K_ST)
    on its rig at its mean measured load, and the tire's events marked where they sit."""
    tire: str
    kt_nm_per_rad: np.ndarray
    kst_nm_per_rad: np.ndarray
    v_star_mps: np.ndarray  # (kt, kst); NaN where there is no de-stabilizing speed
    marks: tuple[PlaneMark, ...]


def kt_kst_planes(frame) -> list[KtKstPlane]:
    """One plane per tire of the summary table whose rows name its tire and rig files; a tire on
    a rigid rig has no K_ST axis (the 3-state model) and no plane."""
    import polars as pl

    from ..models import load_rig, load_tire, sweep

    out = []
    ok = frame.filter(pl.col("tire_file").is_not_null() & pl.col("rig_file").is_not_null())
    for tire_name in sorted(ok["tire"].drop_nulls().unique().to_list()):
        t = ok.filter(pl.col("tire") == tire_name)
        first = t.row(0, named=True)
        tire, rig = load_tire(first["tire_file"]), load_rig(first["rig_file"])
        if rig.suspension != "compliant":
            continue
        loads = t["normal_load_n"].drop_nulls()
        load = float(loads.mean()) if loads.len() else None
        v = sweep(tire, rig, {"kt_nm_per_rad": KT_PLANE_NM_PER_RAD, "kst_nm_per_rad": KST_GRID_NM_PER_RAD},
                  normal_load_n=load).v_star_mps
        marks = tuple(PlaneMark(r["file"], float(r["kt_effective_nm_per_rad"]),
                                float(load_rig(r["rig_file"]).kst_nm_per_rad), r["v_star_measured_mps"])
                      for r in t.iter_rows(named=True) if r["kt_effective_nm_per_rad"] is not None)
        out.append(KtKstPlane(tire_name, KT_PLANE_NM_PER_RAD, KST_GRID_NM_PER_RAD, np.asarray(v, float), marks))
    return out
