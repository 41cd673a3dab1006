"""The one way to read a file a user or a log names beside the log itself (a DBC, a channel map,
a manifest, a tire or rig file): never a FIFO nobody writes (the read would block for ever), a
device (``/dev/zero`` never ends) or a file far larger than such a file is — each refused with a
one-line error naming the file and what it is. Logs themselves may be large: ``check_log`` only
asks that they are regular files.

The primitive sits beside its error in ``models/errors.py`` (the one module every package may
import: ``models/params.py`` reads tire and rig files through it too); this is its interface.
"""
from __future__ import annotations

from pathlib import Path

from ..models.errors import InputFileError, check_regular_file, read_regular_file

__all__ = ["MAX_SIDE_FILE_BYTES", "InputFileError", "check_log", "check_regular_file", "read_bytes_checked",
           "read_text_checked"]

MAX_SIDE_FILE_BYTES = 16 << 20  # a DBC, a channel map, a manifest, a parameter file: far below this


def read_bytes_checked(path: str | Path, *, max_bytes: int = MAX_SIDE_FILE_BYTES, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` (``InputFileError`` otherwise;
    ``FileNotFoundError`` when there is none)."""
    return read_regular_file(path, what=what, max_bytes=max_bytes)


def read_text_checked(path: str | Path, *, max_bytes: int = MAX_SIDE_FILE_BYTES, what: str = "file",
                      encoding: str = "utf-8") -> str:
    """As ``read_bytes_checked``, decoded; text that is not ``encoding`` is an ``InputFileError``
    saying where (a binary file given for a text one)."""
    raw = read_regular_file(path, what=what, max_bytes=max_bytes)
    try:
        return raw.decode(encoding)
    except UnicodeDecodeError as exc:
        raise InputFileError(str(path), f"the {what} is not {encoding} text (byte {exc.start}: "
                                        f"{raw[exc.start:exc.start + 1]!r})") from None


def check_log(path: str | Path) -> int:
    """The size of a log when it is a regular file; a FIFO, a device or a folder is refused."""
    return check_regular_file(path, what="log")


REMOTE_MARK = ".fetched-from"  # in a remote cache folder (replay/remote.py): the URL its log came from


def fetched_copy(path: str | Path) -> bool:
    """Whether a local log is the copy of a remote one (its cache folder holds the mark)."""
    return (Path(path).parent / REMOTE_MARK).exists()


def beside(rel) -> bool:
    """Whether a name in a manifest is a file beside the log: relative, not climbing out, not a URL."""
    from pathlib import PurePosixPath

    return (isinstance(rel, str) and bool(rel) and "://" not in rel and not PurePosixPath(rel).is_absolute()
            and ".." not in PurePosixPath(rel).parts and not rel.startswith("\\"))


def other_than_named(path: Path, meta: dict, key: str, given: Path, *, flag: str) -> None:
    """A file given by ``flag`` where the log's manifest names another under ``key`` (a different
    content): said in a DecodeWarning. A DBC of another rig can decode a log whose ids it shares,
    into values that are wrong and look right."""
    from .errors import DecodeError

    if not meta.get(key):
        return
    try:
        named = named_beside(path, meta, key, flag=flag)
        if not named.is_file() or named.stat().st_size > MAX_SIDE_FILE_BYTES or not given.is_file():
            return
        same = named.read_bytes() == given.read_bytes()
    except (OSError, ValueError, DecodeError):  # unreadable, or a remote log naming a local file: nothing to compare
        return
    if not same:
        from .can_signals import DecodeWarning
        from .notes import note

        note(f"{path}: {flag} {given.name} is not the {key} its manifest names ({meta[key]}, a different file): if "
             f"it belongs to another rig its values are wrong though they decode", DecodeWarning, stacklevel=3)


def named_beside(path: Path, meta: dict, key: str, *, flag: str) -> Path:
    """The file a log's manifest or metadata names under ``key``, beside the log; a fetched
    (remote) log may name only files beside it on its remote (never one of this machine's)."""
    from .errors import DecodeError

    name = meta[key]
    if fetched_copy(path) and not beside(name):
        raise DecodeError(str(path), f"its metadata names {key} = {name!r}, not a file beside the log: a remote log "
                                     f"reads only files beside it (pass {flag} FILE)")
    return path.parent / name

