"""The batch's summary table, defined once: each column's name, dtype, unit and how it is read
from an analyzed event. The rows and the parquet/CSV schema both come from ``TABLE``; a new
column is one line.

A row is made from an ``EventRow``: the log's summary, one event's summary, the analysis and the
warnings reading it gave. A log that has no event, or cannot be read, is one row with only the
file, status and error (and what is known of tire and test).
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from .analysis.result import UNREADABLE, UNSTABLE, EventResult, LogResult, LogStatus
from .analysis.oscillation import STATUSES


@dataclass(frozen=True)
class EventRow:
    """What one row of the table is read from: the log's file and summary, one event's summary, the
    analysis and the log's warnings."""
    file: str
    log: LogResult  # Analysis.summary()
    event: EventResult  # EventAnalysis.summary()
    analysis: Any  # Analysis
    warnings: str | None


@dataclass(frozen=True)
class Column:
    """One column of the table: its name, dtype, unit and how its value is read from an ``EventRow``."""
    name: str
    dtype: str  # "str", "int" or "float"
    unit: str  # "" when none; the name carries it too
    value: Callable[[EventRow], Any]
    doc: str = ""


def _ci(i: int, key: str = "v_star_measured_ci_mps") -> Callable[[EventRow], Any]:
    return lambda r: (getattr(r.event, key) or (None, None))[i]


def _kt_effective(r: EventRow):
    from ..models.stability import tangent_kt_at

    v_ref = r.event.v_star_model_mps or r.event.v_lock_mps
    return tangent_kt_at(r.analysis.tire, r.analysis.rig, v_ref, normal_load_n=r.event.normal_load_n)


def _warnings(r: EventRow):
    ends = None if r.event.t_stop_s is not None else "the log ends before the drum stops"
    return "; ".join(w for w in (r.warnings, ends) if w) or None


def _checks(r: EventRow):
    """What the consistency and model checks found (checks.py, model_checks.py): ``[code] message``."""
    found = [c for c in getattr(r.analysis, "checks", ()) if c.code != "reading"]
    return "; ".join(f"[{c.code}] {c.message}" for c in found) or None


def _test_start(r: EventRow):
    """The log's first sample as UTC date and time, when its timestamps are absolute."""
    from datetime import datetime, timezone

    t0 = r.analysis.recording.start_epoch_s
    if not 1e8 < t0 < 1e10:  # log time from 0 (a DAQ's own clock): no date in the log
        return r.analysis.recording.metadata.get("test_date")
    return datetime.fromtimestamp(t0, timezone.utc).strftime("%Y-%m-%d %H:%M:%S")


def _digest(suffixes: tuple[str, ...]) -> Callable[[EventRow], Any]:
    """The first 12 hex digits of the SHA-256 of the input file with one of ``suffixes`` (which DBC,
    which channel map: two runs that differ there differ here); None when the log read none."""
    def value(r: EventRow):
        import hashlib
        from pathlib import Path

        for f in r.analysis.recording.inputs:
            if Path(f).suffix.lower() in suffixes and Path(f).is_file():
                return hashlib.sha256(Path(f).read_bytes()).hexdigest()[:12]
        return None
    return value


def _event(key: str) -> Callable[[EventRow], Any]:
    """A field of the event's result (enums as their values: the table holds plain strings)."""
    def value(r: EventRow):
        x = getattr(r.event, key)
        return str(x) if isinstance(x, StrEnum) else x
    return value


TABLE = (
    Column("file", "str", "", lambda r: r.file, "the log"),
    Column("tire", "str", "", lambda r: r.log.tire),
    Column("test_id", "str", "", lambda r: r.log.test_id),
    Column("test_start_utc", "str", "", _test_start, "the log's first sample (absolute timestamps), or the manifest's test_date"),
    Column("dbc_sha256", "str", "", _digest((".dbc",)), "which DBC decoded it: its SHA-256, first 12 hex digits"),
    Column("channels_sha256", "str", "", _digest((".toml",)), "which channel map (the default map included), likewise"),
    Column("event", "int", "", _event("event"), "index of the braking event in the log"),
    Column("normal_load_n", "float", "N", _event("normal_load_n"), "mean measured F_z after lock"),
    Column("v0_mps", "float", "m/s", _event("v0_mps"), "drum speed at brake apply"),
    Column("v_lock_mps", "float", "m/s", _event("v_lock_mps")),
    Column("v_rest_mps", "float", "m/s", _event("v_rest_mps"), "drum speed when the hub came to rest"),
    Column("hub_rest_after_lock_s", "float", "s", lambda r: r.event.t_rest_s - r.event.t_lock_s,
           "the lock's approach: from the hub below the lock speed to the hub at rest"),
    Column("v_star_measured_mps", "float", "m/s", _event("v_star_measured_mps"), "when the status is measured"),
    Column("v_star_measured_ci_low_mps", "float", "m/s", _ci(0), "95 % interval"),
    Column("v_star_measured_ci_high_mps", "float", "m/s", _ci(1)),
    Column("v_star_measured_bound_mps", "float", "m/s", _event("v_star_measured_bound_mps"),
           "above: v* >= bound; below: v* <= bound"),
    Column("amplitude_to_noise", "float", "", _event("amplitude_to_noise"), "not_observable: where the mode was lost"),
    Column("v_star_model_mps", "float", "m/s", _event("v_star_model_mps"), "Hopf speed at the event's load"),
    Column("v_star_model_ci_low_mps", "float", "m/s", _ci(0, "v_star_model_ci_mps"), "over the load's +-2 sd band, and the fitted parameters' 95 % when the tire file has them"),
    Column("v_star_model_ci_high_mps", "float", "m/s", _ci(1, "v_star_model_ci_mps")),
    Column("v_star_difference_mps", "float", "m/s", _event("v_star_difference_mps"), "measured - model"),
    Column("v_star_model_fitted_mps", "float", "m/s", _event("v_star_model_fitted_mps"),
           "a large oscillation: the model with C_T refitted to it (the model's value, not measured)"),
    Column("peak_sigma_measured_per_s", "float", "1/s", _event("peak_sigma_measured_per_s")),
    Column("peak_sigma_model_per_s", "float", "1/s", _event("peak_sigma_model_per_s")),
    Column("mode_frequency_hz", "float", "Hz", _event("mode_frequency_hz")),
    Column("kt_effective_nm_per_rad", "float", "N m/rad", _kt_effective,
           "tangent sidewall stiffness at the locked equilibrium at v* (Figure 4's axis)"),
    Column("status", "str", "", _event("v_star_measured_status"),
           ", ".join(STATUSES) + "; " + ", ".join(LogStatus)),
    Column("method", "str", "", _event("v_star_measured_method"), "the estimate v* measured came from"),
    Column("measured_from", "str", "", lambda r: "+".join(r.event.v_star_measured_from),
           "the recording's roles v* measured was read from (ring_speed_radps; +wheel_speed_radps: the hub's combined in)"),
    Column("model_rms_error_ratio", "float", "", _event("model_rms_error_ratio"),
           "RMS(measured - model) / RMS(measured) of the ring speed over the first second after rest"),
    Column("sigma_rms_difference_per_s", "float", "1/s", _event("sigma_rms_difference_per_s"),
           "RMS(sigma measured - sigma of the model) over every window of the event"),
    Column("error", "str", "", lambda r: None),
    Column("warnings", "str", "", _warnings, "what reading the log warned about"),
    Column("checks", "str", "", _checks, "what the consistency and model checks found: [code] message"),
    Column("spec", "str", "", lambda r: None, "batch --spec: pass, fail, unknown (the data cannot tell), not judged"),
    Column("spec_reason", "str", "", lambda r: None, "batch --spec: why (each criterion's numbers)"),
    Column("tire_file", "str", "", lambda r: r.analysis.tire.source),
    Column("rig_file", "str", "", lambda r: r.analysis.rig.source),
)
COLUMNS = [c.name for c in TABLE]
UNITS = {c.name: c.unit for c in TABLE}
_HINTS = {"str": str | None, "int": int | None, "float": float | None}

Row = dataclasses.make_dataclass(
    "Row", [(c.name, _HINTS[c.dtype], dataclasses.field(default=None)) for c in TABLE], frozen=True)
Row.__module__ = __name__  # (Python 3.11's make_dataclass has no module=): pickled to and from workers
Row.__doc__ = ("One row of the batch's summary table: one event, or a log without one (its status a "
               "``LogStatus``); one field per column of ``TABLE``, in its order, with its name and unit.")


def event_rows(file: str, analysis, warnings: str | None) -> list[Row]:
    """The rows of an analyzed log: one per event, or one "no event" row."""
    log = analysis.summary()
    if not log.events:
        return [dataclasses.replace(error_row(file, LogStatus.NO_EVENT, None), tire=_text(log.tire),
                                    test_id=_text(log.test_id), warnings=_text(warnings or None),
                                    tire_file=_text(analysis.tire.source), rig_file=_text(analysis.rig.source))]
    return [Row(**{c.name: _text(c.value(EventRow(file, log, e, analysis, warnings))) for c in TABLE})
            for e in log.events]


def error_row(file: str, status: LogStatus, what: str | None) -> Row:
    """The row of a log that gave no event row: every column None but ``file``, ``status`` and
    ``error`` (``what``)."""
    return Row(file=_text(str(file)), status=str(status), error=_text(what))


def row_of(doc: dict) -> Row:
    """A row back from its JSON form (the batch's cache, a worker's answer): ``serialise.typed``."""
    from .serialise import typed

    return typed(Row, doc)


def rows_of(frame) -> list[Row]:
    """The summary frame's rows as ``Row`` objects (what code that walks the table row by row reads)."""
    return [Row(**r) for r in frame.iter_rows(named=True)]


def summary_frame(rows: list[Row]):
    """The rows as a polars frame with the table's columns and dtypes."""
    import polars as pl

    dtypes = {"str": pl.Utf8, "int": pl.Int64, "float": pl.Float64}
    schema = {c.name: dtypes[c.dtype] for c in TABLE}
    return pl.DataFrame([tuple(_text(getattr(r, c)) for c in COLUMNS) for r in rows], schema=schema, orient="row")


def _text(value):
    """A cell as UTF-8 the table can hold: a file name's undecodable bytes (lone surrogates, as
    Python keeps them) as U+FFFD; a URL's credentials redacted (``safe_text.redact_urls``: the
    table is what summary.csv, report.md, report.html and comparison.rrd show)."""
    if isinstance(value, str):
        from .safe_text import redact_urls

        return redact_urls(value.encode("utf-8", "surrogateescape").decode("utf-8", "replace"))
    return value


def mismatched(row: Row) -> bool:
    """Measured and model v* disagree beyond their intervals (the two intervals do not overlap)."""
    m, k = row.v_star_measured_mps, row.v_star_model_mps
    if m is None or k is None:
        return False

    def given(x, default):
        return default if x is None else x

    lo, hi = given(row.v_star_measured_ci_low_mps, m), given(row.v_star_measured_ci_high_mps, m)
    klo, khi = given(row.v_star_model_ci_low_mps, k), given(row.v_star_model_ci_high_mps, k)
    return hi < klo or khi < lo


# --fail-on NAME -> whether a row fails the batch
FAIL_ON = {"error": lambda r: r.status in UNREADABLE, "unstable": lambda r: r.status in UNSTABLE,
           "mismatch": mismatched}
