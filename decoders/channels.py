"""Channel mapping: the roles the analysis needs -> where a log keeps them, and in what unit.

A mapping file is TOML. Each role lists one or more candidate sources, tried in order; the
first that the log has is used, so one file serves a rig's CAN logs and its MCAP files::

    [roles.dyno_speed_mps]
    sources = [
      { signal = "DrumEncoder.DrumSpeed" },                         # CAN: message.signal (unit from the DBC)
      { topic = "/rig/drum", field = "dyno_speed_mps", unit = "m/s" },  # MCAP: topic + field
    ]

An optional role with ``sources = []`` is one the rig does not measure (e.g. the sidewall
twist on the paper's rig): it is not read even where the log has it.

``unit`` overrides the DBC's unit (and is required for MCAP fields); every value is
converted to the SI unit the role's name carries. ``sign = -1`` flips a sensor mounted the
other way round.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .errors import MappingError


@dataclass(frozen=True)
class Role:
    """What the analysis knows of one role: a new role is one record here (and its sources in
    ``default_channels.toml``; ``propose.RECOGNISERS`` if ``inspect`` should find it by behaviour)."""
    quantity: str  # the kind of unit it is measured in (UNITS)
    required: bool  # the analysis needs it
    what: str  # what it is, for messages
    # the lowest and highest value a working rig's sensor can give, SI; outside it a value is not a
    # measurement (a saturated or garbage signal, 0xFF payloads, inf): left empty and warned about
    plausible: tuple[float, float]


ROLES: dict[str, Role] = {
    "dyno_speed_mps": Role("speed", True, "drum (road) surface speed", (-5.0, 100.0)),
    "wheel_speed_radps": Role("angular_speed", True, "hub (wheel) angular speed", (-500.0, 500.0)),
    "ring_speed_radps": Role("angular_speed", True, "ring (belt) angular speed", (-500.0, 500.0)),
    "normal_load_n": Role("force", True, "normal load on the tire", (0.0, 1e5)),
    "brake_torque_nm": Role("torque", False, "brake torque on the hub", (-1e5, 1e5)),
    "brake_pressure_pa": Role("pressure", False, "brake line pressure", (-1e6, 5e7)),
    "ring_twist_rad": Role("angle", False, "ring-to-hub sidewall twist", (-3.2, 3.2)),
    "test_phase": Role("count", False, "rig controller's test phase code", (-1e9, 1e9)),
}

# unit as written in DBCs and mapping files -> (quantity, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "m/s": ("speed", 1.0), "km/h": ("speed", 1 / 3.6), "kph": ("speed", 1 / 3.6), "mph": ("speed", 0.44704),
    "rad/s": ("angular_speed", 1.0), "rpm": ("angular_speed", 2 * math.pi / 60), "1/min": ("angular_speed", 2 * math.pi / 60),
    "deg/s": ("angular_speed", math.pi / 180),
    "N": ("force", 1.0), "kN": ("force", 1e3), "daN": ("force", 10.0), "kgf": ("force", 9.80665),
    "Nm": ("torque", 1.0), "N.m": ("torque", 1.0), "N*m": ("torque", 1.0), "kNm": ("torque", 1e3),
    "Pa": ("pressure", 1.0), "kPa": ("pressure", 1e3), "bar": ("pressure", 1e5), "MPa": ("pressure", 1e6),
    "psi": ("pressure", 6894.757293168),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180), "mrad": ("angle", 1e-3),
    "": ("count", 1.0),
}


@dataclass(frozen=True)
class Source:
    """One candidate place for a role: a CAN ``message.signal`` or an MCAP ``topic`` + ``field``."""

    signal: str | None = None
    topic: str | None = None
    field: str | None = None
    unit: str | None = None
    sign: float = 1.0

    def describe(self) -> str:
        """The source as a recording and its messages name it: ``CAN signal M.S`` or ``MCAP <topic> field <f>``."""
        return f"CAN signal {self.signal}" if self.signal else f"MCAP {self.topic} field {self.field}"


@dataclass(frozen=True)
class ChannelMap:
    """A channel mapping as loaded: each role's candidate sources in the order they are tried,
    and the file it came from."""
    roles: dict[str, tuple[Source, ...]]
    source: str  # the file it came from
    own_roles: frozenset[str] = frozenset()  # roles the user's file maps (checked first in errors)

    @property
    def required(self) -> list[str]:
        """The roles every log must map (``ROLES`` marked required)."""
        return [r for r, spec in ROLES.items() if spec.required]


DEFAULT_MAP = Path(__file__).with_name("default_channels.toml")


def si_factor(unit: str, role: str, where: str) -> float:
    """The factor from ``unit`` to the SI unit of ``role``; ``MappingError`` (at ``where``) for
    an unknown unit or one of another quantity."""
    quantity = ROLES[role].quantity
    if unit not in UNITS:
        raise MappingError(where, f"unit {unit!r} of {role} is not known (known: "
                                  f"{', '.join(u for u, (q, _) in UNITS.items() if q == quantity)})")
    q, factor = UNITS[unit]
    if q != quantity:
        raise MappingError(where, f"{role} is a {quantity.replace('_', ' ')}, but its unit {unit!r} is a "
                                  f"{q.replace('_', ' ')}")
    return factor


def load_map(path: str | Path | None = None) -> ChannelMap:
    """The map in ``path``; roles it does not mention keep the default map's sources."""
    if path is None:
        return _load(DEFAULT_MAP)
    own = _load(Path(path))
    return ChannelMap({**_load(DEFAULT_MAP).roles, **own.roles}, own.source, frozenset(own.roles))


def _source(path: Path, role: str, where: str, s) -> Source:
    """One candidate source of a role in a mapping file, checked."""
    if not isinstance(s, dict):
        raise MappingError(str(path), f"{where} must be a table")
    extra = set(s) - {"signal", "topic", "field", "unit", "sign"}
    if extra:
        raise MappingError(str(path), f"{where}: unknown key(s) {', '.join(sorted(extra))}")
    for key in ("signal", "topic", "field", "unit"):
        if key in s and not isinstance(s[key], str):
            raise MappingError(str(path), f"{where}: {key} must be a string, got {s[key]!r}")
    if ("signal" in s) == ("topic" in s):
        raise MappingError(str(path), f"{where} needs either signal = 'Message.Signal' or topic + field")
    if "signal" in s and "." not in s["signal"]:
        raise MappingError(str(path), f"{where}: signal must be 'Message.Signal', got {s['signal']!r}")
    if "topic" in s and ("field" not in s or "unit" not in s):
        raise MappingError(str(path), f"{where}: an MCAP source needs field and unit")
    if "unit" in s:
        si_factor(s["unit"], role, f"{path}: {where}")
    sign = s.get("sign", 1.0)
    if sign not in (1, -1, 1.0, -1.0):
        raise MappingError(str(path), f"{where}: sign must be 1 or -1")
    return Source(s.get("signal"), s.get("topic"), s.get("field"), s.get("unit"), float(sign))


def _load(path: Path) -> ChannelMap:
    from .safe_io import read_text_checked

    if not path.exists():
        raise FileNotFoundError(2, "No such file or directory", str(path))
    text = read_text_checked(path, what="channel map")  # never a FIFO, a device or a huge file
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MappingError(str(path), f"not valid TOML: {exc}") from None
    roles_doc = doc.get("roles")
    if not isinstance(roles_doc, dict):
        raise MappingError(str(path), "no [roles] table")
    roles: dict[str, tuple[Source, ...]] = {}
    for role, spec in roles_doc.items():
        if role not in ROLES:
            raise MappingError(str(path), f"unknown role {role!r} (known: {', '.join(ROLES)})")
        if not isinstance(spec, dict) or not isinstance(spec.get("sources"), list):
            raise MappingError(str(path), f"roles.{role} needs a 'sources' list")
        if not spec["sources"] and ROLES[role].required:
            raise MappingError(str(path), f"roles.{role}: the analysis needs it, so its 'sources' list cannot be empty")
        cands = [_source(path, role, f"roles.{role}.sources[{i}]", s) for i, s in enumerate(spec["sources"])]
        roles[role] = tuple(cands)
    return ChannelMap(roles, str(path))
