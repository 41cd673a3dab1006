"""Outputs are never left half-written under their final name, never written over an input, and
never reported written when the disk did not take them."""
from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from .errors import OutputError


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name one file (links resolved; a path that does not exist is no file)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve() and Path(a).exists()


def refuse_inputs(output: str | Path, inputs, *, what: str = "output", hint: str = "") -> None:
    """``OutputError`` when ``output`` is one of ``inputs`` (the same file after resolving links):
    writing it would destroy what is being read."""
    for src in inputs:
        if src is not None and same_file(output, src):
            raise OutputError(str(output), f"the {what} is the input {src}: writing it would overwrite what is "
                                           f"read{hint}")


def refuse_input_folder(out_dir: str | Path, inputs) -> None:
    """``OutputError`` when an output folder is a file or one of the input folders (links resolved):
    its outputs would mix into (or overwrite) what is read."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(str(out_dir), "the output folder is a file (one of the inputs?): name a folder")
    for item in inputs:
        if Path(item).is_dir() and same_file(item, out_dir):
            raise OutputError(str(out_dir), f"the output folder is the input folder {item}: name another folder")


def _check_final(final: Path) -> None:
    """A final name that exists must be a regular file: a device (/dev/full), a FIFO or a folder
    would be replaced by the rename (as root, even /dev's nodes)."""
    try:
        mode = os.stat(final).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        kind = "a folder" if stat.S_ISDIR(mode) else "a device, FIFO or socket"
        raise OutputError(str(final), f"is {kind}, not a file to write")


def check_written(path: Path, *, expected_bytes: int | None = None) -> int:
    """Flush ``path`` to the disk (fsync: a full disk says so here, not later) and check that what
    was written is there: its size, ``expected_bytes`` when the writer knows it, else not empty.
    Returns the size; ``OutputError`` when the disk did not take it."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        raise OutputError(str(path), "the writer left no file (the disk may be full)") from None
    try:
        os.fsync(fd)
        size = os.fstat(fd).st_size
    except OSError as exc:
        raise OutputError(str(path), f"could not be flushed to the disk ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if expected_bytes is not None and size != expected_bytes:
        raise OutputError(str(path), f"holds {size} of the {expected_bytes} bytes written (the disk may be full)")
    if expected_bytes is None and size == 0:
        raise OutputError(str(path), "is empty after writing (the disk may be full)")
    return size


def _disk_full(folder: Path) -> bool:
    try:
        st = os.statvfs(folder)
    except OSError:
        return False
    return st.f_bavail * st.f_frsize < 64 << 10  # under 64 kB left for an unprivileged writer


def _temp_prefix(final: Path, *, name_max: int = 255) -> str:
    """``.NAME.``, or where that with mkstemp's 8 characters and the suffix would pass the file
    system's name limit (a final name near 255 bytes), ``.`` and a hash of the name: the temporary
    file must fit wherever the final one does."""
    import hashlib

    prefix = f".{final.name}."
    room = name_max - 8 - len(f".part{''.join(final.suffixes)[-32:]}".encode())
    if len(prefix.encode()) <= room:
        return prefix
    return f".{hashlib.sha1(final.name.encode('utf-8', 'surrogateescape')).hexdigest()[:16]}."


@contextlib.contextmanager
def atomic_path(final: str | Path, *, expected_bytes=None, allow_empty: bool = False):
    """Yield a temporary path beside ``final``; on success it is checked (``check_written``:
    fsync'd, its size ``expected_bytes()`` when given — a callable, asked after the block — else
    not empty unless ``allow_empty``) and renamed to ``final``.

    On any exception (or Ctrl-C) the temporary file is removed and ``final`` is untouched. The
    temporary name keeps the final suffix, so writers that pick a format by suffix work. A final
    name that is a device, a FIFO or a folder is refused before anything is written.
    """
    final = Path(final)
    _check_final(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(final), suffix=f".part{''.join(final.suffixes)[-32:]}",
                               dir=final.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    try:
        try:
            yield tmp_path
        except Exception as exc:  # a writer's own error kind (polars, rerun) for a full disk: said as such
            if isinstance(exc, OutputError) or not _disk_full(final.parent):
                raise
            raise OutputError(str(final), f"could not be written: the disk is full ({type(exc).__name__})") from None
        if not (allow_empty and tmp_path.exists() and tmp_path.stat().st_size == 0):
            check_written(tmp_path, expected_bytes=None if expected_bytes is None else expected_bytes())
        os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; the final file gets the usual mode
        os.replace(tmp_path, final)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()
