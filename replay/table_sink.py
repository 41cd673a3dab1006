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


# zstd, the codec every Parquet reader has, at its fastest level: on a 10 M-frame decode's table
# encoding took 0.9 s against 1.2 s at polars' default level (3), for a file 22 % larger
# (121 MB against 99 MB; lz4: 0.65 s but 165 MB). A decode's output is read again, not archived.
PARQUET_ZSTD_LEVEL = 1


def _sink_parquet(lf, path: Path) -> None:
    lf.sink_parquet(path, compression="zstd", compression_level=PARQUET_ZSTD_LEVEL)


def _sink_csv(lf, path: Path) -> None:
    lf.sink_csv(path)


# output suffix -> how a LazyFrame is written (CSV slices carry hex payloads: see ``write_slices``)
TABLE_SINKS = {".parquet": _sink_parquet, ".csv": _sink_csv}


def _rows_parquet(path: Path) -> int:
    """The rows a Parquet file's footer says it holds (polars reads the footer alone; pyarrow's
    reader would be another library to import)."""
    import polars as pl

    return int(pl.scan_parquet(path).select(pl.len()).collect().item())


def _rows_csv(path: Path) -> int:
    """Data lines of a CSV polars wrote (a header, then one line per row: numbers, hex, no quotes)."""
    lines, last = 0, b"\n"
    with open(path, "rb") as f:
        while block := f.read(16 << 20):
            lines += block.count(b"\n")
            last = block[-1:]
    return max(lines + (last != b"\n") - 1, 0)


# output suffix -> the rows the written file holds, read back from it (what the disk took)
ROWS_HELD = {".parquet": _rows_parquet, ".csv": _rows_csv}


def sink_for(path: Path):
    """How a table goes to ``path`` (by its suffix); OutputError for a suffix no sink writes."""
    sink = TABLE_SINKS.get(path.suffix.lower())
    if sink is None:
        raise OutputError(str(path), f"cannot write {path.suffix or 'files without a suffix'} "
                                     f"(known: {', '.join(TABLE_SINKS)})")
    return sink


def write_slices(path: Path, slices: Iterable, schema: dict, *, name: str | Path | None = None) -> int:
    """Write polars frames ``slices`` (all of ``schema``) to ``path`` by its suffix; returns the
    rows written. An exception raised while making the slices is raised here, after polars
    stops (the caller writes to a temporary name and discards it). What was written is read back
    (``ROWS_HELD``): a file holding fewer rows than were written (a full disk) is an
    ``OutputError``, as is a write that fails; ``name`` is the output's name for the messages."""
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

    name = path if name is None else name
    try:
        sink(register_io_source(source, schema=pl.Schema(schema)), path)
    except Exception as exc:  # polars wraps an IO error (a full disk) in its own kinds
        if state["error"] is not None:
            raise state["error"] from None
        raise OutputError(str(name), f"could not be written: {_first_line(exc)}") from None
    if state["error"] is not None:
        raise state["error"]
    held = _held(path, name)
    if held != state["rows"]:
        raise OutputError(str(name), f"holds {held} of the {state['rows']} rows written (the disk may be full)")
    return state["rows"]


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _held(path: Path, name) -> int:
    from .atomic import check_written

    try:
        check_written(path)  # flushed to the disk, not empty (a header at least)
    except OutputError as exc:
        raise OutputError(str(name), exc.what) from None
    try:
        return ROWS_HELD[path.suffix.lower()](path)
    except Exception as exc:  # a file cut by a full disk does not parse
        raise OutputError(str(name), f"does not read back ({_first_line(exc)}): the disk may be full") from None
