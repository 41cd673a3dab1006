"""A lab's pass/fail criteria for ``batch --spec SPEC.toml`` (issue #38, item 5): per tire (or ``"*"``
for every tire), what each braking event must show. Each criterion is a ``Criterion`` in
``CRITERIA`` (one registry: a new criterion is a new entry); each judges a row of the batch table
to ``pass``, ``fail`` or ``unknown`` - the data cannot tell (a v* not observable, an interval that
straddles the limit), never counted as a pass.

SPEC.toml::

    [tire."*"]                      # every tire
    v_star_max_mps = 5.0            # v* (its whole 95 % interval, or its bound) at most this:
                                    # "no growth above 5 m/s"
    statuses = ["measured", "stable_above_floor", "below"]   # the statuses allowed
    model_agrees = true             # no model_disagrees warning (the tire file describes the tire)

    [tire.tire2]                    # this tire's own (over "*")
    v_star_max_mps = 4.9
    v_star_min_mps = 3.0
    normal_load_n = [2000, 2200]    # judge only events at loads in this range (others: not judged)
"""
from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .analysis.result import LogStatus, Status
from .batch_table import Row
from .errors import ReplayError

PASS, FAIL, UNKNOWN, NOT_JUDGED = "pass", "fail", "unknown", "not judged"


@dataclass(frozen=True)
class Criterion:
    """One criterion of a spec: its TOML key, the type its value must have, the judge of a row
    (``(row, value) -> (verdict, why)``) and its help text."""
    key: str
    kind: type  # what the TOML value must be
    judge: Callable[[Row, object], tuple[str, str]]  # (row, value) -> (verdict, why)
    help: str


def _num(x) -> float | None:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def _v_star_at_most(row: Row, limit: float) -> tuple[str, str]:
    """The whole interval at or below the limit: pass; above it: fail; straddling: unknown. A bound
    decides where it can (below <= limit: pass; above > limit: fail); stable to the floor passes."""
    st, v = row.status, _num(row.v_star_measured_mps)
    lo, hi = _num(row.v_star_measured_ci_low_mps), _num(row.v_star_measured_ci_high_mps)
    bound = _num(row.v_star_measured_bound_mps)
    if st == Status.MEASURED and v is not None:
        lo, hi = (v, v) if lo is None or hi is None else (lo, hi)
        if hi <= limit:
            return PASS, f"v* {v:.2f} m/s (to {hi:.2f}) <= {limit:g}"
        if lo > limit:
            return FAIL, f"v* {v:.2f} m/s (from {lo:.2f}) > {limit:g}"
        return UNKNOWN, f"v* {v:.2f} m/s, its interval {lo:.2f}-{hi:.2f} straddles {limit:g}"
    if st == Status.STABLE_ABOVE_FLOOR:
        return PASS, "stable down to the floor"
    if st == Status.BELOW and bound is not None:
        return (PASS, f"v* <= {bound:.2f} <= {limit:g}") if bound <= limit else (UNKNOWN, f"v* <= {bound:.2f}: "
                                                                                          f"not shown <= {limit:g}")
    if st == Status.ABOVE and bound is not None and bound > limit:
        return FAIL, f"v* >= {bound:.2f} > {limit:g}"
    return UNKNOWN, f"v* {st.replace('_', ' ')}: cannot tell against {limit:g}"


def _v_star_at_least(row: Row, limit: float) -> tuple[str, str]:
    st, v = row.status, _num(row.v_star_measured_mps)
    lo, hi = _num(row.v_star_measured_ci_low_mps), _num(row.v_star_measured_ci_high_mps)
    bound = _num(row.v_star_measured_bound_mps)
    if st == Status.MEASURED and v is not None:
        lo, hi = (v, v) if lo is None or hi is None else (lo, hi)
        if lo >= limit:
            return PASS, f"v* {v:.2f} m/s (from {lo:.2f}) >= {limit:g}"
        if hi < limit:
            return FAIL, f"v* {v:.2f} m/s (to {hi:.2f}) < {limit:g}"
        return UNKNOWN, f"v* {v:.2f} m/s, its interval {lo:.2f}-{hi:.2f} straddles {limit:g}"
    if st == Status.ABOVE and bound is not None and bound >= limit:
        return PASS, f"v* >= {bound:.2f} >= {limit:g}"
    if st == Status.STABLE_ABOVE_FLOOR or (st == Status.BELOW and bound is not None and bound < limit):
        return FAIL, f"v* {'below the floor' if bound is None else f'<= {bound:.2f}'} < {limit:g}"
    return UNKNOWN, f"v* {st.replace('_', ' ')}: cannot tell against {limit:g}"


def _statuses(row: Row, allowed: list) -> tuple[str, str]:
    ok = row.status in allowed
    return (PASS if ok else FAIL), f"status {row.status}" + ("" if ok else f" not in {', '.join(allowed)}")


def _model_agrees(row: Row, want: bool) -> tuple[str, str]:
    disagrees = "[model_disagrees]" in (row.checks or "")
    if not want:
        return PASS, "not asked"
    return (FAIL, "model_disagrees: the tire file does not describe this tire") if disagrees else (PASS, "model agrees")


CRITERIA = {c.key: c for c in (
    Criterion("v_star_max_mps", float, _v_star_at_most, "v* at most this (no growth above it), m/s"),
    Criterion("v_star_min_mps", float, _v_star_at_least, "v* at least this, m/s"),
    Criterion("statuses", list, _statuses, "the statuses allowed"),
    Criterion("model_agrees", bool, _model_agrees, "no model_disagrees warning"),
)}
SCOPE = {"normal_load_n"}  # keys that choose the events judged, not criteria


@dataclass(frozen=True)
class Spec:
    """A loaded spec: its file and each tire's criteria (``"*"``: every tire's)."""
    source: str
    tires: dict[str, dict]  # tire name or "*" -> its criteria (and scope)

    def for_tire(self, tire: str | None) -> dict:
        """The criteria for ``tire``: those for every tire, updated with the tire's own."""
        return {**self.tires.get("*", {}), **self.tires.get(tire or "", {})}


def load_spec(path: Path) -> Spec:
    """SPEC.toml (module doc) -> a ``Spec``; a mistake is a ``ReplayError`` naming the file and key."""
    try:
        doc = tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ReplayError(str(path), f"not a spec file: {type(exc).__name__}: {str(exc)[:160]}") from None
    tires = doc.get("tire")
    if not isinstance(tires, dict) or not tires or set(doc) - {"tire"}:
        raise ReplayError(str(path), 'a spec has [tire."*"] and/or [tire.NAME] tables only')
    for name, crit in tires.items():
        if not isinstance(crit, dict):
            raise ReplayError(str(path), f"tire.{name}: a table of criteria")
        for key, value in crit.items():
            if key in SCOPE:
                if not (isinstance(value, list) and len(value) == 2 and all(isinstance(x, int | float) for x in value)):
                    raise ReplayError(str(path), f"tire.{name}.{key}: [low, high]")
                continue
            c = CRITERIA.get(key)
            if c is None:
                raise ReplayError(str(path), f"tire.{name}.{key}: unknown criterion (known: "
                                             f"{', '.join(sorted(CRITERIA))}, and {', '.join(sorted(SCOPE))})")
            ok = isinstance(value, int | float) and not isinstance(value, bool) if c.kind is float else isinstance(value, c.kind)
            if not ok:
                raise ReplayError(str(path), f"tire.{name}.{key}: {c.help} ({c.kind.__name__})")
    return Spec(str(path), tires)


def judge(spec: Spec, row: Row) -> tuple[str, str]:
    """One row of the batch table: (pass / fail / unknown / not judged, the reasons)."""
    if row.status in (LogStatus.ERROR, LogStatus.INTERNAL_ERROR, LogStatus.NO_EVENT):
        return NOT_JUDGED, "no event to judge"
    crit = spec.for_tire(row.tire)
    lo_hi = crit.get("normal_load_n")
    fz = _num(row.normal_load_n)
    if lo_hi and (fz is None or not lo_hi[0] <= fz <= lo_hi[1]):
        return NOT_JUDGED, f"F_z {fz:.0f} N outside {lo_hi[0]:g}-{lo_hi[1]:g}" if fz is not None else "no F_z"
    results = [(CRITERIA[k].judge(row, v)) for k, v in crit.items() if k in CRITERIA]
    if not results:
        return NOT_JUDGED, "no criterion for this tire"
    for verdict in (FAIL, UNKNOWN):
        why = [w for v, w in results if v == verdict]
        if why:
            return verdict, "; ".join(why)
    return PASS, "; ".join(w for _, w in results)
