"""The fit's JSON document (``FITTED.fit.json`` and ``fit --json``) as typed objects, written by
``serialise.dumps`` and described by the result schema (``replay/schema.py``: ``FitDocument``):
the logs and tire file, every parameter's state, value, sd and 95 % interval, the covariance, the
drum's residual, the torsion fit of each event, what the fit assumed and how each event's v*
moved with the fitted tire."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .fit import PARAMETERS, TIRE_KEYS, FitResult
from .fit_checks import VStarShift


@dataclass(frozen=True)
class FittedParameter:
    """One parameter of the fit: fitted, fixed or not identifiable, its value (the tire file's
    unit, ``unit``; ``kt``: the factor on the stiffness law), sd and 95 % interval where fitted."""
    state: str  # "fitted", "fixed" or "not_identifiable"
    value: float
    sd: float | None
    ci95: tuple[float, float] | None
    tire_key: str  # the tire file's key it sets
    unit: str
    reason: str  # why it was not fitted ("" when it was)
    per_event: tuple[float, ...]  # each event's own value (the torsion parameters)


@dataclass(frozen=True)
class Covariance:
    """The 1-sigma covariance of the fitted parameters, in the order named."""
    parameters: tuple[str, ...]
    matrix: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class EventRef:
    """A braking event the fit used: its log and its index in that log."""
    log: str
    event: int


@dataclass(frozen=True)
class TorsionPerEvent:
    """One event's torsion fit (the oscillation after lock): C_T [N m s/rad], the stiffness law's
    factor, K_T at lock [N m/rad], the channels fitted and their residual and noise (their units)."""
    log: str
    event: int
    ct_nms_per_rad: float
    ct_se_nms_per_rad: float
    kt_factor: float
    kt_factor_se: float
    kt_at_lock_nm_per_rad: float
    channels: tuple[str, ...]
    residual_rms: dict[str, float]
    noise_rms: dict[str, float]


@dataclass(frozen=True)
class FitDocument:
    """What ``rigreplay fit`` found (its .fit.json; ``fit --json``)."""
    logs: tuple[str, ...]
    tire_file: str
    parameters: dict[str, FittedParameter]
    kt_at_lock_nm_per_rad: float | None
    kt_at_lock_sd_nm_per_rad: float | None
    covariance: Covariance
    drum_residual_rms_mps: float  # (null: no drum was fitted)
    events: tuple[EventRef, ...]
    torsion_per_event: tuple[TorsionPerEvent, ...]
    skipped: tuple[str, ...]  # the events (or logs) left out, each with why
    assumptions: tuple[str, ...]  # what the fit took from the files instead of the data (fit_checks.py)
    v_star_shifts: tuple[VStarShift, ...]  # each event's v* before and after (fit_checks.py)


def fit_document(res: FitResult, logs: list[Path], tire_file: Path, *, assumptions=(), shifts=()) -> FitDocument:
    """The document of the fit ``res`` of ``logs`` from ``tire_file``, with what it assumed and the
    v* shifts (``fit_checks``)."""
    params = {x: FittedParameter(p.state, p.value, p.sd, tuple(p.ci95) if p.ci95 else None, TIRE_KEYS[x][0],
                                 TIRE_KEYS[x][1], p.reason, tuple(p.per_event))
              for x in PARAMETERS for p in (res.parameters[x],)}
    torsion = tuple(TorsionPerEvent(ev.log, ev.index, t.ct_nms_per_rad, t.ct_se_nms_per_rad, t.kt_factor,
                                    t.kt_factor_se, t.kt_at_lock_nm_per_rad, tuple(t.measured), dict(t.residual_rms),
                                    dict(t.noise_rms)) for ev, t in res.torsion)
    cov = Covariance(tuple(res.covariance_names), tuple(tuple(float(v) for v in row) for row in res.covariance))
    return FitDocument(tuple(str(x) for x in logs), str(tire_file), params, res.kt_at_lock_nm_per_rad,
                       res.kt_at_lock_sd_nm_per_rad, cov, res.drum_residual_rms_mps,
                       tuple(EventRef(ev.log, ev.index) for ev in res.events), torsion, tuple(res.skipped),
                       tuple(assumptions), tuple(shifts))
