"""Tire and rig parameters: frozen dataclasses, loaded from TOML and validated once, here.

Every physical quantity carries its unit in its name. The TOML keys are the field names.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ParameterError

# Rule for the LuGre load-distribution factor kappa. docs/model.md (assumption): the OCR lost the
# formula; "uniform" is the uniform-load approximation kappa = 7 / (6 L) quoted from
# Canudas de Wit et al. 2003. A tire file may instead give ``kappa_per_m`` directly.
KAPPA_RULES = {"uniform": lambda patch_length_m: 7.0 / (6.0 * patch_length_m)}


@dataclass(frozen=True)
class SidewallTable:
    """Nonlinear sidewall: tangent stiffness dT/d(dtheta) against deflection.

    docs/model.md (assumption): the table is the *tangent* stiffness; the torque is its integral
    (piecewise-linear tangent, so piecewise-quadratic torque). Beyond the last point the
    tangent stays at its last value. The sidewall is symmetric: T(-x) = -T(x).
    """

    deflection_rad: tuple[float, ...]
    tangent_nm_per_rad: tuple[float, ...]


UNCERTAIN_KEYS = ("mu_s", "mu_c", "vs_mps", "alpha", "ct_nms_per_rad", "kt_factor")


@dataclass(frozen=True)
class ParameterCovariance:
    """A tire file's ``[uncertainty]`` table: the 1-sigma covariance of some of its values, by key
    (``kt_factor``: a factor on the stiffness law, nominally 1)."""

    parameters: tuple[str, ...]
    covariance: tuple[tuple[float, ...], ...]

    def matrix(self):
        """The covariance as an (n, n) numpy array, in the order of ``parameters``."""
        import numpy as np

        return np.array(self.covariance, float)


@dataclass(frozen=True)
class Tire:
    """A tire's parameters (a tire file, docs/model.md): sidewall stiffness (a constant K_T or a
    table) and damping, ring inertia, radius, contact patch, LuGre bristles and Stribeck curve."""

    name: str
    ct_nms_per_rad: float
    jr_kgm2: float
    radius_m: float
    patch_length_m: float
    sigma0_per_m: float
    sigma1_s_per_m: float
    sigma2_s_per_m: float
    mu_s: float
    mu_c: float
    vs_mps: float
    alpha: float
    kappa_per_m: float
    kt_nm_per_rad: float | None = None
    kt_table: SidewallTable | None = None
    source: str = field(default="<memory>", compare=False)
    # the fitted values' covariance (``rigreplay fit`` writes it); None: no uncertainty known
    uncertainty: ParameterCovariance | None = field(default=None, compare=False)

    def tangent_stiffness_nm_per_rad(self, deflection_rad: float) -> float:
        """K_T at a deflection (the constant K_T when the tire has no table)."""
        if self.kt_table is None:
            return float(self.kt_nm_per_rad)
        import numpy as np

        t = self.kt_table
        return float(np.interp(abs(deflection_rad), t.deflection_rad, t.tangent_nm_per_rad))


@dataclass(frozen=True)
class Rig:
    """A rig's parameters (a rig file): its suspension (rigid: the 3-state model; compliant: the
    5-state one, with K_ST, C_ST, J_w), the drum's equivalent mass and the nominal load."""

    name: str
    suspension: str  # "rigid" (3-state model) or "compliant" (5-state model)
    drum_mass_kg: float
    normal_load_n: float
    kst_nm_per_rad: float = 9400.0
    cst_nms_per_rad: float = 9.0
    jw_kgm2: float = 0.2
    source: str = field(default="<memory>", compare=False)

    @property
    def model_states(self) -> int:
        """The model's number of states: 3 for a rigid suspension, 5 for a compliant one."""
        return SUSPENSIONS[self.suspension]


SUSPENSIONS = {"rigid": 3, "compliant": 5}

# key -> (required, may be zero)
_TIRE_NUMBERS = {
    "ct_nms_per_rad": (True, False),
    "jr_kgm2": (True, False),
    "radius_m": (True, False),
    "patch_length_m": (True, False),
    "sigma0_per_m": (True, False),
    "sigma1_s_per_m": (True, True),
    "sigma2_s_per_m": (True, True),
    "mu_s": (True, False),
    "mu_c": (True, False),
    "vs_mps": (True, False),
    "alpha": (True, False),
    "kappa_per_m": (False, False),
    "kt_nm_per_rad": (False, False),
}
_TIRE_OTHER = {"name", "kappa_rule", "kt_table", "uncertainty"}
_RIG_NUMBERS = {
    "drum_mass_kg": (True, False),
    "normal_load_n": (True, False),
    "kst_nm_per_rad": (False, False),
    "cst_nms_per_rad": (False, True),
    "jw_kgm2": (False, False),
}
_RIG_OTHER = {"name", "suspension"}

# key -> (lowest, highest) value a real tire or rig has, in the key's unit (docs/model.md's table).
# Outside it a value is a typo or a unit slip, and the model goes numerically wild long before
# (1e300 stiffness: eigenvalues that do not converge; 1e-300 inertia: a 0 Hz mode): an error
# naming the key, not an answer.
PLAUSIBLE_RANGES: dict[str, tuple[float, float]] = {
    "ct_nms_per_rad": (1e-3, 1e4),
    "jr_kgm2": (1e-3, 1e3),
    "radius_m": (0.05, 5.0),
    "patch_length_m": (1e-3, 2.0),
    "sigma0_per_m": (1.0, 1e9),
    "sigma1_s_per_m": (0.0, 1e4),
    "sigma2_s_per_m": (0.0, 1e3),
    "mu_s": (1e-3, 10.0),
    "mu_c": (1e-3, 10.0),
    "vs_mps": (1e-4, 1e3),
    "alpha": (1e-2, 1e2),
    "kappa_per_m": (1e-3, 1e5),
    "kt_nm_per_rad": (1e2, 1e7),
    "kt_table.tangent_nm_per_rad": (1e2, 1e7),
    "kt_table.deflection_rad": (0.0, 10.0),
    "drum_mass_kg": (1.0, 1e6),
    "normal_load_n": (1.0, 1e6),
    "kst_nm_per_rad": (1e2, 1e8),
    "cst_nms_per_rad": (0.0, 1e5),
    "jw_kgm2": (1e-3, 1e3),
}
MAX_PARAMETER_FILE_BYTES = 16 << 20  # a tire or rig file is a few hundred bytes



def _shown(value) -> str:
    """A value in an error line: a number as it is; anything else by its type and size only - a
    parameter file may be one a log's manifest named, whose content an error never quotes."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return repr(value)
    if isinstance(value, str):
        return f"a string of {len(value)} characters"
    return f"a {type(value).__name__}"

def _number(source: str, key: str, value: Any, *, may_be_zero: bool, plausible: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(source, key, f"must be a number, got {_shown(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise ParameterError(source, key, f"must be finite, got {value!r}")
    if x < 0 or (x == 0 and not may_be_zero):
        raise ParameterError(source, key, f"must be {'>= 0' if may_be_zero else '> 0'}, got {value!r}")
    lo, hi = PLAUSIBLE_RANGES.get(key, (-math.inf, math.inf)) if plausible else (-math.inf, math.inf)
    if not lo <= x <= hi:
        raise ParameterError(source, key, f"{value!r} is outside the plausible range {lo:g} .. {hi:g} "
                                          "(docs/model.md, 'Plausible parameter values')")
    return x


def _check_keys(source: str, data: dict, numbers: dict, other: set) -> None:
    known = set(numbers) | other
    for key in data:
        if key not in known:
            raise ParameterError(source, key, f"unknown key{_other_kind(data, known)} (known: {', '.join(sorted(known))})")
    for key, (required, _) in numbers.items():
        if required and key not in data:
            raise ParameterError(source, key, "missing")


def _other_kind(data: dict, known: set) -> str:
    """``: this is a rig file`` (or a tire file) where the keys are the other kind's: the two files
    given the wrong way round (--tire RIG --rig TIRE)."""
    for kind, (numbers, other) in (("rig", (_RIG_NUMBERS, _RIG_OTHER)), ("tire", (_TIRE_NUMBERS, _TIRE_OTHER))):
        theirs = set(numbers) | other
        if theirs != known and set(data) <= theirs and len(set(data) - known) >= 2:
            return f": this is a {kind} file (swapped with the other?)"
    return ""


def _table(source: str, data: Any) -> SidewallTable:
    key = "kt_table"
    if not isinstance(data, dict) or set(data) != {"deflection_rad", "tangent_nm_per_rad"}:
        raise ParameterError(source, key, "must be a table with exactly deflection_rad and tangent_nm_per_rad")
    x = data["deflection_rad"]
    k = data["tangent_nm_per_rad"]
    if not isinstance(x, list) or not isinstance(k, list) or len(x) != len(k) or len(x) < 2:
        raise ParameterError(source, key, "deflection_rad and tangent_nm_per_rad must be lists of equal length >= 2")
    # the table's shape first (numbers, signs, order), then each value against its plausible range
    xs = [_number(source, f"{key}.deflection_rad", v, may_be_zero=True, plausible=False) for v in x]
    ks = [_number(source, f"{key}.tangent_nm_per_rad", v, may_be_zero=False, plausible=False) for v in k]
    if xs[0] != 0.0:
        raise ParameterError(source, f"{key}.deflection_rad", "must start at 0 rad")
    if any(b <= a for a, b in zip(xs, xs[1:], strict=False)):
        raise ParameterError(source, f"{key}.deflection_rad", "must be strictly increasing")
    for name, vals in (("deflection_rad", xs), ("tangent_nm_per_rad", ks)):
        for v in vals:
            _number(source, f"{key}.{name}", v, may_be_zero=True)
    return SidewallTable(tuple(xs), tuple(ks))


def tire_from_dict(data: dict, *, source: str = "<memory>") -> Tire:
    """A ``Tire`` from a tire file's table (``source`` names it in errors): every number
    checked (finite, > 0 or >= 0, inside its plausible range), exactly one of ``kt_nm_per_rad`` or
    ``[kt_table]``. Raises ``ParameterError``."""
    _check_keys(source, data, _TIRE_NUMBERS, _TIRE_OTHER)
    values = {k: _number(source, k, data[k], may_be_zero=z) for k, (_, z) in _TIRE_NUMBERS.items() if k in data}
    has_kt, has_table = "kt_nm_per_rad" in data, "kt_table" in data
    if has_kt == has_table:
        raise ParameterError(source, "kt_nm_per_rad", "give exactly one of kt_nm_per_rad or [kt_table]")
    table = _table(source, data["kt_table"]) if has_table else None
    if "kappa_per_m" in data and "kappa_rule" in data:
        raise ParameterError(source, "kappa_rule", "give kappa_rule or kappa_per_m, not both")
    if "kappa_per_m" not in values:
        rule = data.get("kappa_rule", "uniform")
        if rule not in KAPPA_RULES:
            raise ParameterError(source, "kappa_rule", f"unknown rule {_shown(rule)} (known: {', '.join(KAPPA_RULES)})")
        values["kappa_per_m"] = KAPPA_RULES[rule](values["patch_length_m"])
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ParameterError(source, "name", "must be a string")
    unc = _uncertainty(source, data["uncertainty"]) if "uncertainty" in data else None
    return Tire(name=name, kt_table=table, source=source, uncertainty=unc, **values)


def _uncertainty(source: str, doc) -> ParameterCovariance:
    if not isinstance(doc, dict) or not isinstance(doc.get("parameters"), list) or not isinstance(
            doc.get("covariance"), list):
        raise ParameterError(source, "uncertainty", "needs parameters = [...] and covariance = [[...], ...]")
    names = doc["parameters"]
    bad = [x for x in names if x not in UNCERTAIN_KEYS]
    if bad:
        raise ParameterError(source, "uncertainty", f"unknown parameter(s) {bad} (known: {', '.join(UNCERTAIN_KEYS)})")
    rows = doc["covariance"]
    if len(rows) != len(names) or any(not isinstance(r, list) or len(r) != len(names) for r in rows):
        raise ParameterError(source, "uncertainty", f"covariance must be {len(names)} x {len(names)}")
    try:
        cov = tuple(tuple(float(x) for x in r) for r in rows)
    except (TypeError, ValueError):
        raise ParameterError(source, "uncertainty", "covariance entries must be numbers") from None
    if any(not math.isfinite(x) for r in cov for x in r) or any(cov[i][i] < 0 for i in range(len(cov))):
        raise ParameterError(source, "uncertainty", "covariance must be finite with a non-negative diagonal")
    return ParameterCovariance(tuple(names), cov)


def rig_from_dict(data: dict, *, source: str = "<memory>") -> Rig:
    """A ``Rig`` from a rig file's table (``source`` names it in errors); a compliant
    suspension needs its stiffness, damping and hub inertia. Raises ``ParameterError``."""
    _check_keys(source, data, _RIG_NUMBERS, _RIG_OTHER)
    suspension = data.get("suspension")
    if suspension not in SUSPENSIONS:
        raise ParameterError(source, "suspension", f"must be one of {', '.join(SUSPENSIONS)}, got {_shown(suspension)}")
    if suspension == "compliant":
        for key in ("kst_nm_per_rad", "cst_nms_per_rad", "jw_kgm2"):
            if key not in data:
                raise ParameterError(source, key, "missing (required for a compliant suspension)")
    values = {k: _number(source, k, data[k], may_be_zero=z) for k, (_, z) in _RIG_NUMBERS.items() if k in data}
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ParameterError(source, "name", "must be a string")
    return Rig(name=name, suspension=suspension, source=source, **values)


def _read_toml(path: str | Path) -> dict:
    from .errors import read_regular_file

    path = Path(path)
    try:  # never a FIFO, a device (/dev/zero) or a huge file: refused before anything is read
        raw = read_regular_file(path, what="parameter file", max_bytes=MAX_PARAMETER_FILE_BYTES)
    except FileNotFoundError:
        raise ParameterError(str(path), None, "no such file") from None
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ParameterError(str(path), None, f"not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(str(path), None, f"not valid TOML: {exc}") from None


def load_tire(path: str | Path) -> Tire:
    """A tire file (TOML) as a ``Tire``; raises ``ParameterError`` naming the file, key and reason."""
    return tire_from_dict(_read_toml(path), source=str(path))


def load_rig(path: str | Path) -> Rig:
    """A rig file (TOML) as a ``Rig``; raises ``ParameterError`` naming the file, key and reason."""
    return rig_from_dict(_read_toml(path), source=str(path))


def check_value(source: str, key: str, value: float, *, plausible: bool = False) -> float:
    """A parameter value by the same rules as in a file (finite; > 0, or >= 0 where zero is allowed;
    with ``plausible``, inside its ``PLAUSIBLE_RANGES`` too, as a file's values are: a sweep's)."""
    rules = {**_TIRE_NUMBERS, **_RIG_NUMBERS}
    may_be_zero = rules[key][1] if key in rules else False
    return _number(source, key, value, may_be_zero=may_be_zero, plausible=plausible)
