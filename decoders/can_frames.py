"""Layer 1: raw CAN frames from any log python-can reads, as one polars frame.

The reader registry is keyed by suffix like python-can's ``MESSAGE_READERS`` (whose
readers it uses); ``.gz`` of a text format is opened through python-can's gzip support.
A log that breaks off (truncated, corrupt) keeps the frames read so far and warns with the
frame count and time where it stopped.
"""
from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path

import numpy as np
import polars as pl

from .frame_rows import append_message, frame_of

from .errors import CorruptLogError, TruncatedLogWarning, UnsupportedFormatError, not_content_hint
from .fast_can import RawFrames, iter_fast
from .align import TimestampWarning
from .formats import CAN_FORMATS, CanFormat, LogFormat, format_of
from .notes import note
from .safe_io import check_log

MAX_PAYLOAD_BYTES = 64  # CAN FD

FRAME_SCHEMA = {
    "t_s": pl.Float64, "channel": pl.Utf8, "arbitration_id": pl.UInt32, "is_extended_id": pl.Boolean,
    "is_fd": pl.Boolean, "is_remote_frame": pl.Boolean, "is_error_frame": pl.Boolean, "dlc": pl.UInt8,
    "payload": pl.Binary,
}


# The functions a format's record (formats.CAN_FORMATS) names: completeness checks, line preambles

def blf_short(reader, path: Path) -> str | None:
    """BLF's header states the file's size: a shorter file was cut."""
    size = path.stat().st_size
    declared = getattr(reader, "file_size", None)
    return f"the header declares {declared} bytes but the file has {size}" if declared and size < declared else None


def asc_cut(reader, path: Path) -> str | None:
    """Why an ASC log that read without error is incomplete (no 'End TriggerBlock' in its last
    256 bytes), or None when it is whole."""
    from .fast_can.asc import asc_cut

    with open(path, "rb") as f:
        f.seek(max(0, path.stat().st_size - 256))
        return asc_cut(f.read())


def asc_preamble(text: str) -> str:
    """An ASC log's header: what python-can's reader needs before any line."""
    from .fast_can.asc import _asc_header_end

    return text[:_asc_header_end(text.encode())[0]]


def first_line(text: str) -> str:
    """A CSV log's header line."""
    return text[:text.find("\n") + 1]


def no_preamble(text: str) -> str:
    """A candump log's lines need no header before them: the empty text."""
    return ""


def read_frames(path: str | Path, *, fmt: LogFormat | None = None) -> pl.DataFrame:
    """All frames of a CAN log (``t_s`` as the log gives it, seconds), as one polars frame.

    BLF, ASC and candump go through the compiled parsers of ``fast_can`` (same frames,
    ~10× faster); anything they do not handle, and every other format, through python-can.
    """
    from .fast_can.common import concat_frames

    return frames_table(concat_frames(list(iter_frames(path, fmt=fmt))))


def iter_frames(path: str | Path, *, fmt: LogFormat | None = None, index=None, plan=None):
    """The frames of a CAN log as ``RawFrames`` batches, in log order: a BLF a group of containers
    at a time (bounded memory whatever its length), other formats in one batch. A log that breaks
    off warns (``TruncatedLogWarning``) once its last batch is read. A BLF only: ``index``
    (``fast_can.blf_containers.GroupIndex``) is filled with where each group's frames lie, ``plan``
    (``GroupPlan``) reads only its groups (and says no damage: the read that made its index did);
    other formats ignore both (read whole). ``fmt``: the log's format where the caller found it
    (``replay.logs.open_log``); else from its name."""
    path = Path(path)
    fmt = fmt or format_of(path)
    if fmt.family != "can":
        raise UnsupportedFormatError(str(path), f"is not a CAN log ({fmt.suffix}): read it with open_recording")
    if not path.exists():
        raise FileNotFoundError(2, "No such file or directory", str(path))
    check_log(path)  # a FIFO or a device is refused: reading one would block or never end
    fast = iter_fast(path, fmt, index=index, plan=plan)
    if fast is None:
        fast = iter([raw_from_frame(_read_with_python_can(path, fmt))])
    return _checked(path, fast)


def _checked(path: Path, batches):
    """The batches with python-can's frames for the stretches the compiled parser declined, the
    frames of implausible timestamps dropped (``align.implausible_times``: one rule for every
    format) and counted in one note saying where, and the log's end checked."""
    from .fast_can import Unparsed

    n, first, last = 0, None, None
    odd = [0, None, None]  # dropped frames, the first one's frame number, the time of the frame before it
    for b in batches:
        if isinstance(b, Unparsed):  # lines the compiled parser declined: python-can reads them
            b = dataclasses.replace(_text_with_python_can(path, b), incomplete=b.incomplete)
        b = _plausible_times(b, n, last, odd)
        if b.t_s.size:
            first = b.t_s[0] if first is None else first
            n, last = n + b.t_s.size, b.t_s[-1]
        if odd[0] and b.incomplete is not None and not b.t_s.size and not n:
            b = dataclasses.replace(b, incomplete=f"{b.incomplete}; every timestamp is implausible")
        if b.incomplete:
            _warn_incomplete(path, n, first, last, b.incomplete)
        yield b
    if odd[0]:
        where = "" if odd[2] is None or first is None else f", after {log_time_text(odd[2], first)}"
        note(f"{path}: {odd[0]} frame(s) with implausible timestamps dropped (not finite, a day or more away from "
             f"the log, or a stretch stepping out of it and back): the first is frame {odd[1] + 1} of the log{where}",
             TimestampWarning, stacklevel=3)


def _plausible_times(b: RawFrames, n_before: int, t_before, odd: list) -> RawFrames:
    """``b`` without its frames of implausible timestamps; ``odd`` counts them (and keeps where the
    first was: its frame number in the log, the time of the plausible frame before it)."""
    from .align import implausible_times
    from .fast_can.common import select_frames

    bad = implausible_times(b.t_s)
    if bad is None:
        return b
    i = int(np.argmax(bad))
    if odd[0] == 0:
        good_before = np.flatnonzero(~bad[:i])
        odd[1] = n_before + i
        odd[2] = float(b.t_s[good_before[-1]]) if good_before.size else t_before
    odd[0] += int(bad.sum())
    return select_frames(b, ~bad)


def _payload_buffers(series: pl.Series) -> tuple[np.ndarray, np.ndarray]:
    """A Binary column's bytes and offsets (arrow's buffers, not copied)."""
    import pyarrow as pa

    arr = series.to_arrow().cast(pa.large_binary())
    if isinstance(arr, pa.ChunkedArray):
        arr = arr.combine_chunks()
    n = len(arr)
    _, off_buf, val_buf = arr.buffers()
    offsets = np.frombuffer(off_buf, np.int64, n + 1, offset=arr.offset * 8) if n else np.zeros(1, np.int64)
    payload = np.frombuffer(val_buf, np.uint8) if val_buf is not None else np.zeros(0, np.uint8)
    return payload, offsets


def raw_from_frame(frames: pl.DataFrame) -> RawFrames:
    """A polars frame table (``FRAME_SCHEMA``) as ``RawFrames`` (what python-can's readers and MCAP
    give, into the same layer as the compiled parsers' output)."""
    payload, offsets = _payload_buffers(frames["payload"])
    n = frames.height
    where: dict = {}  # channel name (or None) -> code, in order of appearance
    codes = np.fromiter((where.setdefault(c, len(where)) for c in frames["channel"].to_list()), np.int64, n)
    names = tuple(where)
    return RawFrames(frames["t_s"].to_numpy(), codes, names, frames["arbitration_id"].to_numpy(),
                     frames["is_extended_id"].to_numpy(), frames["is_fd"].to_numpy(),
                     frames["is_remote_frame"].to_numpy(), frames["is_error_frame"].to_numpy(),
                     frames["dlc"].to_numpy(), payload, offsets)


def log_time_text(t_s: float, t0_s: float) -> str:
    """A time in a log as a person reads it: seconds into the log, and the wall clock (ISO 8601,
    UTC) when the log's timestamps are absolute."""
    import datetime as dt

    text = f"t = {t_s - t0_s:.3f} s into the log"
    if t0_s > 1e8:  # absolute (epoch) timestamps: BLF, candump, MCAP
        text += f" ({dt.datetime.fromtimestamp(t_s, dt.timezone.utc).isoformat(timespec='milliseconds')})"
    return text


def _warn_incomplete(path: Path, n: int, t_first: float | None, t_last: float | None, why: str) -> None:
    if n == 0:
        raise CorruptLogError(str(path), f"no frame could be read ({why})")
    # what a reviewer needs first (where the log stops), then why and what was kept
    note(f"{path}: the log breaks off at {log_time_text(t_last, t_first)} ({why}); keeping the {n} frames read",
         TruncatedLogWarning, stacklevel=3)


def frames_table(raw: RawFrames) -> pl.DataFrame:
    """``RawFrames`` as the polars frame of ``FRAME_SCHEMA`` (one row a frame)."""
    import pyarrow as pa

    n = raw.t_s.size
    payload = pa.LargeBinaryArray.from_buffers(pa.large_binary(), n, [None, pa.py_buffer(raw.offsets),
                                                                      pa.py_buffer(raw.payload)])
    names = pl.Series("channel", list(raw.channel_names), dtype=pl.Utf8)
    return pl.DataFrame({
        "t_s": raw.t_s, "channel": names.gather(raw.channel_code) if n else names.clear(),
        "arbitration_id": raw.arbitration_id, "is_extended_id": raw.is_extended_id, "is_fd": raw.is_fd,
        "is_remote_frame": raw.is_remote_frame, "is_error_frame": raw.is_error_frame, "dlc": raw.dlc,
        "payload": pl.from_arrow(payload),
    }, schema=FRAME_SCHEMA)


@contextlib.contextmanager
def _quiet_destructors():
    """A reader that fails half-way through its constructor (asammdf on a cut MF4) complains
    again from its ``__del__``; that traceback is not for the user: collect it here, silently.
    The caller appends to the yielded list when the constructor failed: only then is there a
    half-built reader to collect (a full collection costs ~0.1 s in a process holding many objects)."""
    import gc
    import sys

    hook = sys.unraisablehook
    sys.unraisablehook = lambda _: None
    failures: list[str] = []
    try:
        yield failures
    finally:
        if failures:
            gc.collect()
        sys.unraisablehook = hook


def _read_with_python_can(path: Path, fmt: LogFormat | None = None) -> pl.DataFrame:
    """Every frame python-can's reader gives (the route for formats without a compiled reader,
    and the reference the compiled readers are tested against)."""
    import can

    fmt = fmt or format_of(path)
    spec, base = fmt.can, fmt.base

    cols: dict[str, list] = {k: [] for k in FRAME_SCHEMA}
    failed = None
    with _quiet_destructors() as failures:
        try:
            reader = can.LogReader(str(path))
        except Exception as exc:  # python-can raises many kinds on a bad header
            failed = str(exc)
            failures.append(failed)
            exc.__traceback__ = None  # let the half-built reader go now, while its complaints are muted
    if failed is not None:
        unreadable = spec.function("unreadable")
        why = (unreadable(path) if unreadable else None) or ("the file is cut or damaged where its block pointers lead"
                                       if "seek" in failed else failed)
        raise CorruptLogError(str(path), not_content_hint(path) or f"cannot open as {base}: {why}; "
                                                                   "nothing could be read")
    try:
        for m in reader:
            append_message(cols, m)
    except Exception as exc:
        salvaged = None if fmt.gz else _salvage_lines(path, spec)
        if salvaged is not None:
            cols, bad = salvaged
            _nothing_salvaged(path, fmt, cols)
            note(f"{path}: {bad[0]} line(s) that are not {base} frames skipped (the first: line {bad[1]}, "
                 f"{type(exc).__name__}: {exc}); keeping the {len(cols['t_s'])} frames read", TruncatedLogWarning,
                 stacklevel=2)
            return frame_of(cols, path, FRAME_SCHEMA)
        n = len(cols["t_s"])
        if n == 0:
            raise CorruptLogError(str(path), not_content_hint(path)
                                  or f"no frame could be read: {type(exc).__name__}: {exc}") from None
        note(f"{path}: the log breaks off at {log_time_text(cols['t_s'][-1], cols['t_s'][0])}, after frame {n} "
             f"({type(exc).__name__}: {exc}); keeping the {n} frames read", TruncatedLogWarning, stacklevel=2)
    else:
        check = None if fmt.gz else spec.function("completeness")  # a .gz ends where gzip says
        why = check(reader, path) if check else None
        if why:
            t = cols["t_s"]
            _warn_incomplete(path, len(t), t[0] if t else None, t[-1] if t else None, why)
    finally:
        stop = getattr(reader, "stop", None)
        if stop is not None:
            with contextlib.suppress(Exception):  # closing a reader of a broken file may fail too
                stop()
    return frame_of(cols, path, FRAME_SCHEMA)


def _nothing_salvaged(path: Path, fmt: LogFormat, cols: dict) -> None:
    """A text log none of whose lines is a frame: a one-line error saying what the file is instead."""
    if cols["t_s"]:
        return
    with open(path, "rb") as f:
        head = f.readline(120).decode("utf-8", "replace").strip()
    hint = f"; {fmt.can.hint}" if fmt.can.hint else ""
    raise CorruptLogError(str(path), not_content_hint(path) or f"no line of it is a {fmt.base} frame (its first line: "
                                                               f"{head!r}){hint}")


def _text_with_python_can(path: Path, part) -> RawFrames:
    """The frames of a stretch of a text log (``fast_can.Unparsed``) through python-can's reader,
    lines it cannot parse skipped (as for a whole log) and counted in a warning."""
    import io

    import can

    spec = CAN_FORMATS[part.base]
    reader = getattr(can, spec.python_can_reader)
    text = part.text.decode("utf-8", "replace")
    cols: dict[str, list] = {k: [] for k in FRAME_SCHEMA}
    try:
        for m in reader(io.StringIO(text)):
            append_message(cols, m)
    except Exception as exc:  # python-can raises many kinds on a garbage line
        salvaged = _salvage_lines(path, spec, text=text)
        if salvaged is None:
            note(f"{path}: a stretch of the log breaks off ({type(exc).__name__}: {exc}); keeping the "
                          f"{len(cols['t_s'])} frames read from it", TruncatedLogWarning, stacklevel=4)
        else:
            cols, (bad, line) = salvaged
            note(f"{path}: {bad} line(s) that are not {part.base} frames skipped (the first: line {line} "
                          f"of a stretch)", TruncatedLogWarning, stacklevel=4)
    return raw_from_frame(frame_of(cols, path, FRAME_SCHEMA))


def _salvage_lines(path: Path, spec: CanFormat, *, text: str | None = None):
    """The frames of a line-per-frame text log (or of ``text``, a stretch of it) read line by
    line after the text each needs (the format's ``line_preamble``), skipping the lines that do
    not parse; (columns, (number of bad lines, first bad line number)), or None for formats
    that are not a frame a line."""
    import io

    import can

    preamble = spec.function("line_preamble")
    if preamble is None or spec.python_can_reader is None:
        return None
    if text is None:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    reader, pre = getattr(can, spec.python_can_reader), preamble(text)
    cols: dict[str, list] = {k: [] for k in FRAME_SCHEMA}
    bad, first = 0, None
    for no, line in enumerate(text[len(pre):].splitlines(True), start=pre.count("\n") + 1):
        if not line.strip():
            continue
        try:
            msgs = list(reader(io.StringIO(pre + line)))
        except Exception:  # python-can raises many kinds on a garbage line
            bad, first = bad + 1, first or no
            continue
        for m in msgs:
            append_message(cols, m)
    return (cols, (bad, first)) if bad else None


def payload_matrix(frames: pl.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(frames, max bytes) uint8 matrix, zero-padded, and each frame's real length."""
    return matrix_of(*_payload_buffers(frames["payload"]))


def matrix_of(payload: np.ndarray, offsets: np.ndarray, rows: np.ndarray | None = None, *, view: bool = False
              ) -> tuple[np.ndarray, np.ndarray]:
    """Frame i's bytes ``payload[offsets[i]:offsets[i+1]]`` as row i of a zero-padded uint8
    matrix (frames, max bytes), and each frame's real length; only frames ``rows`` (increasing
    indices) if given. With ``view``, a log whose frames all have the same length gets a view of ``payload``."""
    starts, length = offsets[:-1], np.diff(offsets)
    n_all = length.size
    if rows is not None and rows.size != n_all:
        starts, length = starts[rows], length[rows]
    n = length.size
    width = int(length.max()) if n else 0
    if width and n == n_all and int(length.min()) == width:  # all the same length: the bytes are the matrix
        flat = payload[offsets[0]:offsets[-1]].reshape(n, width)
        return (flat if view else flat.copy()), length
    out = np.zeros((n, width), np.uint8)
    if width:
        from .fast_can.common import fill_payload_matrix

        fill_payload_matrix(payload, starts, length, out)
    return out, length
