"""The one registry of log formats, for reading and for writing: one record per format.

Two families, each a record (``LogFamily`` in ``FAMILIES``: its metadata's place and its readers
of signals, inventory and raw frames): ``can`` — every suffix python-can reads (``MESSAGE_READERS``) or writes
(``MESSAGE_WRITERS``), ``.gz`` of the text ones, decoded with a DBC, with the test's metadata in
a ``<log>.manifest.json`` sidecar — and ``mcap`` — decoded messages (JSON, protobuf, ROS 2) or
raw CAN frames, the metadata inside the file.

A CAN format's record (``CanFormat`` in ``CAN_FORMATS``) holds every fact the readers need of
it: python-can's reader, the compiled reader of the whole file or of its batches, the check that
says why a log read without an error is incomplete, how a line-per-frame text log is salvaged
line by line, what the file must look like, why a file could not even be opened. A format
python-can reads and no record names is read by python-can alone. A new compiled format is one
record here (and its module). The readers (``recording``, ``can_frames``, ``fast_can``,
``mcap_log``) and the writers (the project's simulator) look a file's format up here and
dispatch on it; nothing else knows a suffix. A log's format is found once, from its name
(``format_of``, called by ``replay.logs.open_log``), and handed down to every reader as a
``LogFormat`` (each reader's ``fmt=``; a reader called without one finds it itself).

The record names its functions as ``"module:attribute"`` below ``rigreplay.decoders`` (resolved
by ``CanFormat.function``, like an entry point): this module is imported by light paths (``is_log``
when a batch globs a folder, the remote fetch) that must not pull numba and the parsers in.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from .errors import UnsupportedFormatError

MANIFEST_SUFFIX = ".manifest.json"
MCAP_SUFFIX = ".mcap"
# what an MCAP file of a rig carries: decoded signals as JSON or protobuf messages, or the raw
# CAN frames (ROS 2 can_msgs/Frame) decoded with a DBC
MCAP_ENCODINGS = ("json", "protobuf", "can")


@dataclass(frozen=True)
class CanFormat:
    """What rigreplay knows of one CAN log format beyond python-can's reader of it. Functions
    are ``"module:attribute"`` below ``rigreplay.decoders``; None where the format has none."""
    base: str  # the suffix without ".gz": ".blf"
    python_can_reader: str | None = None  # python-can's reader class (``can.<name>``), where a line is read alone
    whole: str | None = None  # (bytes, path) -> RawFrames | None: the compiled reader of the file's bytes
    batches: str | None = None  # (bytes, path) -> iterator of RawFrames / Unparsed: the same in bounded memory
    by_path: str | None = None  # (path) -> RawFrames | None: a reader of the file by path (asammdf for MF4)
    compiled_gz: bool = True  # whether the compiled reader reads this format's .gz (a BLF is compressed already)
    indexed: bool = False  # ``batches`` reads groups of containers: takes ``index=`` / ``plan=`` (spans, a survey)
    declared_frames: str | None = None  # (path) -> the frame count the file's header declares, None if unreadable
    completeness: str | None = None  # (python-can reader, path) -> why a log that read without error is incomplete
    line_preamble: str | None = None  # line-per-frame text: (text) -> the text each line is read after
    hint: str | None = None  # what a log of the format looks like (for a file none of whose lines is a frame)
    unreadable: str | None = None  # (path) -> what is missing from a file python-can could not open
    written: bool = True  # the simulator offers it (python-can's writer gives back what was written)

    def function(self, field: str):
        """The function a field names (imported now), or None."""
        ref = getattr(self, field)
        if ref is None:
            return None
        module, _, attr = ref.partition(":")
        return getattr(importlib.import_module(f"{__package__}.{module}"), attr)

    @property
    def compiled(self) -> bool:
        """Whether a compiled reader (of the bytes, in batches, or by path) reads the format."""
        return self.whole is not None or self.batches is not None or self.by_path is not None


CAN_FORMATS = {f.base: f for f in (
    CanFormat(".blf", whole="fast_can.blf:_blf", batches="fast_can.blf:blf_batches", compiled_gz=False,
              indexed=True, declared_frames="fast_can.blf_containers:declared_frames",
              completeness="can_frames:blf_short"),
    CanFormat(".asc", python_can_reader="ASCReader", whole="fast_can.asc:_asc", batches="fast_can.asc:asc_batches",
              completeness="can_frames:asc_cut", line_preamble="can_frames:asc_preamble"),
    CanFormat(".log", python_can_reader="CanutilsLogReader", whole="fast_can.candump:_candump",
              batches="fast_can.candump:candump_batches", line_preamble="can_frames:no_preamble"),
    CanFormat(".csv", python_can_reader="CSVReader", line_preamble="can_frames:first_line",
              hint="python-can's CSV of frames has the columns timestamp,arbitration_id,extended,remote,error,"
                   "dlc,data (a table of signals, such as `rigreplay decode` writes, is not a log)"),
    # MF4: its blocks read directly (fast_can/mf4_blocks.py, the layout by mf4_layout.py), a log of one
    # bus-logging group in batches; a file that reader declines through asammdf's arrays, then python-can
    CanFormat(".mf4", batches="fast_can.mf4_blocks:mf4_batches", by_path="fast_can.mf4:read_mf4",
              unreadable="mf4_layout:unreadable_reason"),
    # python-can writes these, but not as logs rigreplay reads back whole: .txt is a printout, and
    # the SqliteWriter (.db) drops the frames still queued for its writer thread when it stops
    # (a 3451-frame test log came back with 261). The simulator does not offer them.
    CanFormat(".txt", written=False),
    CanFormat(".db", written=False),
)}


@dataclass(frozen=True)
class LogFamily:
    """One family of formats, what every reader of a log of it dispatches on: where its metadata
    lies and the reader of each layer (``"module:attribute"`` below ``rigreplay.decoders``,
    resolved by ``function`` like a ``CanFormat``'s)."""
    name: str  # "can" or "mcap"
    metadata_in_sidecar: bool  # CAN: <log>.manifest.json beside it; MCAP: a metadata record inside
    read_in_spans: bool  # a long log can be read in its events' spans (decoders/spans.py); MCAP: read whole
    signals: str  # (path, LogFormat, dbc, channel map) -> the signals the log offers (recording.py)
    inventory: str  # (path, LogFormat, dbc, (trace samples, window)) -> Inventory (inventory.py)
    frames: str  # (path, LogFormat) -> iterator of RawFrames (raw_log.py)

    def function(self, field: str):
        """The function a field names (imported now)."""
        module, _, attr = getattr(self, field).partition(":")
        return getattr(importlib.import_module(f"{__package__}.{module}"), attr)


FAMILIES = {f.name: f for f in (
    LogFamily("can", True, True, "recording:_from_can", "inventory:_from_can", "raw_log:can_frame_batches"),
    LogFamily("mcap", False, False, "recording:_from_mcap", "inventory:_from_mcap", "raw_log:mcap_frame_batches"),
)}


@dataclass(frozen=True)
class LogFormat:
    """One log format as a suffix names it: its family, the suffix as written and without
    ``.gz``, where its metadata lies and whether it carries raw CAN frames."""
    family: str  # "can" or "mcap"
    suffix: str  # as written: ".blf", ".asc.gz", ".mcap"
    base: str  # without ".gz"
    metadata_in_sidecar: bool  # CAN logs: <log>.manifest.json; MCAP: a metadata record inside
    has_raw_frames: bool  # always for CAN; MCAP only when it carries CAN frames (known after reading)

    @property
    def record(self) -> LogFamily:
        """The family's record (``FAMILIES``): its readers."""
        return FAMILIES[self.family]

    @property
    def can(self) -> CanFormat:
        """The CAN format's record (python-can alone for a suffix no record names)."""
        return CAN_FORMATS.get(self.base) or CanFormat(self.base)

    @property
    def gz(self) -> bool:
        """Whether the log is gzipped (its suffix ends in ``.gz``)."""
        return self.suffix.endswith(".gz")


def log_suffix(path: Path) -> str:
    """A log's suffix, lower case, ``.gz`` kept with the one before it: ``.asc.gz``."""
    s = [x.lower() for x in Path(path).suffixes]
    return "".join(s[-2:]) if s and s[-1] == ".gz" and len(s) >= 2 else (s[-1] if s else "")


def can_read_suffixes() -> set[str]:
    """Every suffix python-can reads a CAN log of (its ``MESSAGE_READERS``)."""
    from can.io.player import MESSAGE_READERS

    return set(MESSAGE_READERS)


def can_write_suffixes() -> set[str]:
    """The suffixes python-can writes that the simulator offers (the formats ``written``)."""
    from can.io.logger import MESSAGE_WRITERS

    return {s for s in MESSAGE_WRITERS if (CAN_FORMATS.get(s) or CanFormat(s)).written}


def known_suffixes(*, writing: bool = False) -> list[str]:
    """Every suffix rigreplay reads (or, ``writing``, the simulator writes)."""
    can = can_write_suffixes() if writing else can_read_suffixes()
    return sorted(can | {MCAP_SUFFIX})


def format_of(path: str | Path, *, writing: bool = False) -> LogFormat:
    """The format of a log by its suffix; ``UnsupportedFormatError`` lists the known ones."""
    suffix = log_suffix(Path(path))
    base = suffix.removesuffix(".gz")
    if suffix == MCAP_SUFFIX:
        return LogFormat("mcap", suffix, base, FAMILIES["mcap"].metadata_in_sidecar, False)
    # a format of our own compiled reader needs no look into python-can's registry (importing
    # python-can imports asammdf and pandas: most of a second)
    ours = not writing and base in CAN_FORMATS and CAN_FORMATS[base].compiled
    if ours or base in (can_write_suffixes() if writing else can_read_suffixes()):
        return LogFormat("can", suffix, base, FAMILIES["can"].metadata_in_sidecar, True)
    what = suffix or "files without a suffix"
    raise UnsupportedFormatError(str(path), f"no {'writer' if writing else 'reader'} for {what} (known: "
                                            f"{', '.join(known_suffixes(writing=writing))}, and .gz of the text ones)")


def is_log(path: str | Path) -> bool:
    """Whether rigreplay has a reader for this file's suffix."""
    try:
        format_of(path)
    except UnsupportedFormatError:
        return False
    return True


def manifest_path(path: str | Path) -> Path:
    """A CAN log's metadata sidecar: ``<log>.manifest.json``."""
    path = Path(path)
    return path.with_name(path.name + MANIFEST_SUFFIX)
