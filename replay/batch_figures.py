"""The data behind the batch's figures, computed here (output code only draws them): for each
tire, the model's v*(K_T) on its rig at its mean measured load — the paper's Figure 4 curve,
with the measured points placed at their effective stiffness (``kt_effective_nm_per_rad``).
A tire with a stiffness table is swept as the linear-K_T tire with all other parameters equal."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .analysis.result import Status
from .batch_table import rows_of

KT_GRID_NM_PER_RAD = np.geomspace(2000.0, 80000.0, 60)


@dataclass(frozen=True)
class KtCurve:
    """The paper's Figure 4 for one tire: the model's v* (m/s) against K_T (N m/rad) on its rig at
    its mean measured load (N)."""
    tire: str
    kt_nm_per_rad: np.ndarray
    v_star_mps: np.ndarray  # NaN where the model has no de-stabilizing speed
    normal_load_n: float | None
    tires: tuple[str, ...] = ()  # (distinct_curves) every tire whose curve this one is

    @property
    def names(self) -> tuple[str, ...]:
        """The tires the curve stands for (``tires``, or its own one)."""
        return self.tires or (self.tire,)


def kt_curves(frame) -> list[KtCurve]:
    """One curve per tire of the summary table whose first row names its tire and rig files."""
    import polars as pl

    from ..models import load_rig, load_tire, sweep

    out = []
    ok = frame.filter(pl.col("tire_file").is_not_null() & pl.col("rig_file").is_not_null())
    for tire_name in sorted(ok["tire"].drop_nulls().unique().to_list()):
        t = ok.filter(pl.col("tire") == tire_name)
        first = rows_of(t.head(1))[0]
        loads = t["normal_load_n"].drop_nulls()
        load = float(loads.mean()) if loads.len() else None
        tire, rig = load_tire(first.tire_file), load_rig(first.rig_file)
        v = sweep(tire, rig, {"kt_nm_per_rad": KT_GRID_NM_PER_RAD}, normal_load_n=load).v_star_mps
        out.append(KtCurve(tire_name, KT_GRID_NM_PER_RAD, np.asarray(v, float), load))
    return out


KST_GRID_NM_PER_RAD = np.geomspace(1000.0, 100000.0, 28)
KT_PLANE_NM_PER_RAD = np.geomspace(2000.0, 80000.0, 28)


@dataclass(frozen=True)
class PlaneMark:
    """One event on a ``KtKstPlane``: where its effective K_T and its rig's K_ST (N m/rad) place it,
    and its measured v* (m/s)."""
    file: str
    kt_nm_per_rad: float  # the event's effective stiffness
    kst_nm_per_rad: float  # its rig's suspension stiffness
    v_star_measured_mps: float | None
    tire: str = ""


@dataclass(frozen=True)
class KtKstPlane:
    """The paper's Figure 5 for one tire: the model's v* over K_T x K_ST (rows K_T, columns K_ST)
    on its rig at its mean measured load, and the tire's events marked where they sit."""
    tire: str
    kt_nm_per_rad: np.ndarray
    kst_nm_per_rad: np.ndarray
    v_star_mps: np.ndarray  # (kt, kst); NaN where there is no de-stabilizing speed
    marks: tuple[PlaneMark, ...]
    tires: tuple[str, ...] = ()  # (distinct_planes) every tire whose plane this one is

    @property
    def names(self) -> tuple[str, ...]:
        """The tires the plane stands for (``tires``, or its own one)."""
        return self.tires or (self.tire,)


def kt_kst_planes(frame) -> list[KtKstPlane]:
    """One plane per tire of the summary table whose rows name its tire and rig files; a tire on
    a rigid rig has no K_ST axis (the 3-state model) and no plane."""
    import polars as pl

    from ..models import load_rig, load_tire, sweep

    out = []
    ok = frame.filter(pl.col("tire_file").is_not_null() & pl.col("rig_file").is_not_null())
    for tire_name in sorted(ok["tire"].drop_nulls().unique().to_list()):
        t = ok.filter(pl.col("tire") == tire_name)
        first = rows_of(t.head(1))[0]
        tire, rig = load_tire(first.tire_file), load_rig(first.rig_file)
        if rig.suspension != "compliant":
            continue
        loads = t["normal_load_n"].drop_nulls()
        load = float(loads.mean()) if loads.len() else None
        v = sweep(tire, rig, {"kt_nm_per_rad": KT_PLANE_NM_PER_RAD, "kst_nm_per_rad": KST_GRID_NM_PER_RAD},
                  normal_load_n=load).v_star_mps
        marks = tuple(PlaneMark(r.file, float(r.kt_effective_nm_per_rad), float(load_rig(r.rig_file).kst_nm_per_rad),
                                r.v_star_measured_mps, tire_name)
                      for r in rows_of(t) if r.kt_effective_nm_per_rad is not None)
        out.append(KtKstPlane(tire_name, KT_PLANE_NM_PER_RAD, KST_GRID_NM_PER_RAD, np.asarray(v, float), marks))
    return out


def _same(a: np.ndarray, b: np.ndarray, tol_mps: float) -> bool:
    """Two v* tables that draw as one: NaN at the same places, within ``tol_mps`` elsewhere."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or not np.array_equal(np.isnan(a), np.isnan(b)):
        return False
    ok = np.isfinite(a)
    return bool(np.all(np.abs(a[ok] - b[ok]) <= tol_mps))


def distinct_curves(curves, *, tol_mps: float = 0.05) -> list[KtCurve]:
    """One curve per distinct v*(K_T) (tires that differ only in K_T, at nearly the same load, have
    the same curve): the first of each group, ``tires`` naming the group."""
    groups: list[list[KtCurve]] = []
    for c in curves:
        g = next((g for g in groups if _same(g[0].kt_nm_per_rad, c.kt_nm_per_rad, 1e-9)
                  and _same(g[0].v_star_mps, c.v_star_mps, tol_mps)), None)
        (g.append(c) if g is not None else groups.append([c]))
    return [replace(g[0], tires=tuple(n for c in g for n in c.names)) for g in groups]


def distinct_planes(planes, *, tol_mps: float = 0.05) -> list[KtKstPlane]:
    """One plane per distinct v* over K_T x K_ST, with every tire's events marked on it."""
    groups: list[list[KtKstPlane]] = []
    for p in planes:
        g = next((g for g in groups if _same(g[0].v_star_mps, p.v_star_mps, tol_mps)
                  and _same(g[0].kst_nm_per_rad, p.kst_nm_per_rad, 1e-9)), None)
        (g.append(p) if g is not None else groups.append([p]))
    return [replace(g[0], marks=tuple(m for p in g for m in p.marks), tires=tuple(n for p in g for n in p.names))
            for g in groups]


@dataclass(frozen=True)
class Figure4Point:
    """One event on Figure 4: its measured v* with the 95 % interval, or the bound its status gives
    (above: v* >= bound; below and stable_above_floor: v* <= bound), at its effective K_T."""
    tire: str
    file: str
    kt_nm_per_rad: float
    status: str
    v_star_mps: float | None
    ci_mps: tuple[float, float] | None
    bound_mps: float | None


BOUND_STATUSES = {Status.ABOVE: ">=", Status.BELOW: "<=", Status.STABLE_ABOVE_FLOOR: "<="}


def figure4_points(frame) -> list[Figure4Point]:
    """Every event of the summary table with a measured v* or a bound on it, and an effective K_T."""
    from .analysis.oscillation import EstimatorOptions

    floor = EstimatorOptions().floor_mps
    out = []
    for r in rows_of(frame):
        if r.kt_effective_nm_per_rad is None or r.tire is None:
            continue
        v, st = r.v_star_measured_mps, r.status
        bound = floor if st == Status.STABLE_ABOVE_FLOOR else r.v_star_measured_bound_mps
        if v is None and (st not in BOUND_STATUSES or bound is None):
            continue
        lo, hi = r.v_star_measured_ci_low_mps, r.v_star_measured_ci_high_mps
        out.append(Figure4Point(r.tire, r.file, float(r.kt_effective_nm_per_rad), st, v,
                                (lo, hi) if v is not None and lo is not None and hi is not None else None,
                                None if v is not None else float(bound)))
    return out
