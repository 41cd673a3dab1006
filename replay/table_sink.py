"""A table written from slices in bounded memory: the slices become a polars LazyFrame (an IO
source plugin) that polars' streaming engine sinks to Parquet or CSV, encoding in parallel."""
from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from .errors import OutputError


def _hex_payload(frame):
    import polars as pl

    if "payload" in frame.columns and frame.schema["payload"] == pl.Binary:  # CSV has no bytes: hex, as candump
        return frame.with_columns(pl.col("payload").bin.encode("hex"))
    return frame


def _sink_parquet(lf, path: Path) -> None:
    lf.sink_parquet(path, compression="zstd")


def _sink_csv(lf, path: Path) -> None:
    lf.sink_csv(path)


# output suffix -> how a LazyFrame is written (CSV slices carry hex payloads: see ``write_slices``)
SINKS = {".parquet": _sink_parquet, ".csv": _sink_csv}


def sink_for(path: Path):
    """How a table goes to ``path`` (by its suffix); OutputError for a suffix no sink writes."""
    sink = SINKS.get(path.suffix.lower())
    if sink is None:
        raise OutputError(str(path), f"cannot write {path.suffix or 'files without a suffix'} "
                                     f"(known: {', '.join(SINKS)})")
    return sink


def write_slices(path: Path, slices: Iterable, schema: dict) -> int:
    """Write polars frames ``slices`` (all of ``schema``) to ``path`` by its suffix; returns the
    rows written. An exception raised while making the slices is raised here, after polars
    stops (the caller writes to a temporary name and discards it)."""
    import polars as pl
    from polars.io.plugins import register_io_source

    sink = sink_for(path)
    hex_csv = path.suffix.lower() == ".csv" and schema.get("payload") == pl.Binary
    if hex_csv:
        schema = {**schema, "payload": pl.Utf8}
    state = {"rows": 0, "error": None}
    it = iter(slices)

    def source(with_columns, predicate, n_rows, batch_size):
        try:
            for frame in it:
                frame = _hex_payload(frame) if hex_csv else frame
                state["rows"] += frame.height
                if with_columns is not None:
                    frame = frame.select(with_columns)
                if predicate is not None:
                    frame = frame.filter(predicate)
                yield frame
        except Exception as exc:  # kept for the caller: polars would wrap it in its own error
            state["error"] = exc

    sink(register_io_source(source, schema=pl.Schema(schema)), path)
    if state["error"] is not None:
        raise state["error"]
    return state["rows"]
