"""The one registry of log formats, for reading and for writing, keyed by suffix.

Two families: ``can`` — every suffix python-can reads (``MESSAGE_READERS``) or writes
(``MESSAGE_WRITERS``), ``.gz`` of the text ones, decoded with a DBC, with the test's metadata in
a ``<log>.manifest.json`` sidecar — and ``mcap`` — decoded messages (JSON, protobuf, ROS 2) or
raw CAN frames, the metadata inside the file. The readers (``recording``, ``can_frames``,
``mcap_log``) and the writers (the project's simulator) look a file's format up here and
dispatch on its family; nothing else knows a suffix.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import UnsupportedFormatError

MANIFEST_SUFFIX = ".manifest.json"
MCAP_SUFFIX = ".mcap"
# what an MCAP file of a rig carries: decoded signals as JSON or protobuf messages, or the raw
# CAN frames (ROS 2 can_msgs/Frame) decoded with a DBC
MCAP_ENCODINGS = ("json", "protobuf", "can")
# python-can writes these, but not as logs rigreplay reads back whole: .txt is a printout, and
# the SqliteWriter (.db) drops the frames still queued for its writer thread when it stops
# (a 3451-frame test log came back with 261). The simulator does not offer them.
_NOT_WRITTEN = {".txt", ".db"}


@dataclass(frozen=True)
class LogFormat:
    family: str  # "can" or "mcap"
    suffix: str  # as written: ".blf", ".asc.gz", ".mcap"
    base: str  # without ".gz"
    metadata_in_sidecar: bool  # CAN logs: <log>.manifest.json; MCAP: a metadata record inside
    has_raw_frames: bool  # always for CAN; MCAP only when it carries CAN frames (known after reading)


def log_suffix(path: Path) -> str:
    s = [x.lower() for x in Path(path).suffixes]
    return "".join(s[-2:]) if s and s[-1] == ".gz" and len(s) >= 2 else (s[-1] if s else "")


def can_read_suffixes() -> set[str]:
    from can.io.player import MESSAGE_READERS

    return set(MESSAGE_READERS)


def can_write_suffixes() -> set[str]:
    from can.io.logger import MESSAGE_WRITERS

    return set(MESSAGE_WRITERS) - _NOT_WRITTEN


def known_suffixes(*, writing: bool = False) -> list[str]:
    can = can_write_suffixes() if writing else can_read_suffixes()
    return sorted(can | {MCAP_SUFFIX})


def format_of(path: str | Path, *, writing: bool = False) -> LogFormat:
    """The format of a log by its suffix; ``UnsupportedFormatError`` lists the known ones."""
    suffix = log_suffix(Path(path))
    base = suffix.removesuffix(".gz")
    if suffix == MCAP_SUFFIX:
        return LogFormat("mcap", suffix, base, False, False)
    can = can_write_suffixes() if writing else can_read_suffixes()
    if base in can:
        return LogFormat("can", suffix, base, True, True)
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
    path = Path(path)
    return path.with_name(path.name + MANIFEST_SUFFIX)
