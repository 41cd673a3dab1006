"""What an analysis reports, as typed objects: one ``EventResult`` per braking event, one
``LogResult`` per log, the v* status an ``Enum``. Every output is made from these by one
function each: ``to_json`` (``analyze --json``, through ``serialise.plain``), ``batch_table`` (the batch's rows),
``measured_text`` (every text that says v* in words: the CLI, the .rrd's summary, the report).
A new field is one line here (and, when it is a batch column, one line in batch_table.TABLE).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import StrEnum

from .checks import Check


class Status(StrEnum):
    """What the data show of v* (docs/estimation.md)."""
    MEASURED = "measured"  # v* with a 95 % interval
    ABOVE = "above"  # sigma > 0 from the lock on: v* >= bound
    BELOW = "below"  # sigma < 0 down to where the data end, above the floor: v* <= bound
    NOT_OBSERVABLE = "not_observable"  # the mode went into the sensor noise before it could turn
    STABLE_ABOVE_FLOOR = "stable_above_floor"  # sigma < 0 down to the floor
    INCONCLUSIVE = "inconclusive"  # a turn, but its interval is wider than the event's speeds
    NONLINEAR = "nonlinear"  # too large for the linear growth rate, and the nonlinear model did not fit


class LogStatus(StrEnum):
    """A batch row's status where there is no v* status: the log has no braking event, or it could
    not be read (its row says why in ``error``)."""
    NO_EVENT = "no event"
    ERROR = "error"  # the user's: the log, a parameter file or the model cannot be used
    INTERNAL_ERROR = "internal error"  # a bug (a batch goes on; the row names the exception)


UNREADABLE = (LogStatus.ERROR, LogStatus.INTERNAL_ERROR)
UNSTABLE = (Status.MEASURED, Status.ABOVE)  # the oscillation grows within the test's speeds

# each status in a reviewer's words (tables, reports)
STATUS_WORDS = {Status.MEASURED: "v* measured", Status.ABOVE: "v* above the test", Status.BELOW: "v* below the data",
                Status.NOT_OBSERVABLE: "not observable (the mode in the noise)",
                Status.STABLE_ABOVE_FLOOR: "stable above the floor", Status.INCONCLUSIVE: "inconclusive",
                Status.NONLINEAR: "too large to estimate"}


class Method(StrEnum):
    """Which estimate gave v* measured: always one from the data (the model refitted to a large
    oscillation is reported beside it, ``v_star_model_fitted_mps``, never as measured)."""
    LINEAR = "linear growth rate"


@dataclass(frozen=True)
class EventResult:
    """One braking event's result: its times and speeds, v* measured (status, value, interval or
    bound, how it was estimated, in words), v* of the model (and of the model refitted to a large
    oscillation: the model's, never measured), the peaks and the model alongside's misfit."""

    event: int
    t_brake_s: float | None
    t_lock_s: float  # the smoothed hub speed below the lock speed
    t_rest_s: float  # the hub at rest: the locked phase the model describes starts
    t_stop_s: float | None  # None: the log ends while the drum still turns
    v_lock_mps: float
    v_rest_mps: float  # the drum speed when the hub came to rest
    v0_mps: float | None  # the drum speed at the brake apply
    normal_load_n: float
    v_star_measured_status: Status
    v_star_measured_note: str
    v_star_measured_method: Method
    # the recording's roles the measurement read the mode from (the hub's where it was combined in)
    v_star_measured_from: tuple[str, ...] = ("ring_speed_radps",)
    v_star_measured_mps: float | None = None  # when measured
    v_star_measured_ci_mps: tuple[float, float] | None = None
    v_star_measured_bound_mps: float | None = None  # above: v* >= bound; below: v* <= bound
    amplitude_to_noise: float | None = None  # not_observable: where the mode was lost
    v_star_model_mps: float | None = None
    v_star_model_ci_mps: tuple[float, float] | None = None
    v_star_model_sd_from_parameters_mps: float | None = None
    peak_sigma_measured_per_s: float | None = None
    peak_sigma_model_per_s: float | None = None
    mode_frequency_hz: float | None = None
    model_status: str = ""
    model_rms_error_ratio: float | None = None  # RMS(measured - model) / RMS(measured), first second after rest
    # the growth rates over the whole event: RMS(sigma measured - sigma of the model) at the windows' speeds
    sigma_rms_difference_per_s: float | None = None
    # a large oscillation: the tire file's model with C_T refitted to its amplitude (nonlinear.py). The
    # model's value, beside the measured one, never in its place
    v_star_model_fitted_mps: float | None = None
    v_star_model_fitted_ci_mps: tuple[float, float] | None = None

    @property
    def v_star_difference_mps(self) -> float | None:
        """v* measured minus the model's [m/s]; None unless both are values."""
        if self.v_star_measured_mps is None or self.v_star_model_mps is None:
            return None
        return self.v_star_measured_mps - self.v_star_model_mps


@dataclass(frozen=True)
class LogResult:
    """One log's result: its events' results, notes, and every warning (reading, consistency
    checks, the model's checks) as ``Check`` objects."""

    file: str
    tire: str
    rig: str
    test_id: str | None
    duration_s: float
    events: tuple[EventResult, ...]
    notes: tuple[str, ...] = ()
    warnings: tuple[Check, ...] = ()  # what reading noticed (code "reading") and the consistency checks


@dataclass(frozen=True)
class UnreadLog:
    """A log of a batch that could not be read: its file, status and what the error said."""
    file: str
    status: LogStatus
    error: str


def to_json(result: LogResult | EventResult) -> dict:
    """The result as JSON-ready plain data (``serialise.plain``: enums as their values, tuples as
    lists, NaN as null), with the derived fields (v_star_difference_mps) included."""
    from ..serialise import plain

    if isinstance(result, LogResult):
        from ..schema import SCHEMA_VERSION

        out = {"schema_version": SCHEMA_VERSION}  # (replay/result.schema.json: the schema it follows)
        out |= {f.name: plain(getattr(result, f.name)) for f in dataclasses.fields(result) if f.name != "events"}
        out["events"] = [to_json(e) for e in result.events]
        return out
    out = {f.name: plain(getattr(result, f.name)) for f in dataclasses.fields(result)}
    out["v_star_difference_mps"] = result.v_star_difference_mps
    return out


def _num(x: float | None, fmt: str = ".2f", none: str = "-") -> str:
    return none if x is None or not math.isfinite(x) else format(x, fmt)


def measured_text(e: EventResult) -> str:
    """v* measured in words: the value and its 95 % interval, or what the data show instead."""
    b = e.v_star_measured_bound_mps
    if e.v_star_measured_mps is not None:
        ci = e.v_star_measured_ci_mps
        return f"{e.v_star_measured_mps:.2f} m/s" + (f" (95 %: {ci[0]:.2f} to {ci[1]:.2f})" if ci else "")
    texts = {Status.ABOVE: f">= {b:.2f} m/s (above the test's speeds)" if b is not None else "above the test's speeds",
             Status.BELOW: f"<= {b:.2f} m/s (below the data)" if b is not None else "below the data",
             Status.STABLE_ABOVE_FLOOR: "none: stable above the floor",
             Status.NOT_OBSERVABLE: "not observable",
             Status.INCONCLUSIVE: "inconclusive (interval wider than the event's speeds)",
             Status.NONLINEAR: "not estimated: the oscillation is too large for the linear growth rate"}
    return texts.get(e.v_star_measured_status, str(e.v_star_measured_status))


def model_text(e: EventResult) -> str:
    """v* of the model in words, with its interval and what it comes from."""
    if e.v_star_model_mps is None:
        return "none"
    out = f"{e.v_star_model_mps:.2f} m/s"
    if e.v_star_model_ci_mps:
        why = "load and fitted parameters" if e.v_star_model_sd_from_parameters_mps else "load"
        out += f" ({why}: {e.v_star_model_ci_mps[0]:.2f} to {e.v_star_model_ci_mps[1]:.2f})"
    return out


number = _num  # formatting a value that may be None or NaN, for the text outputs
