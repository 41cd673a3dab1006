"""Recordings written to .rrd files: under their final name only once complete, and checked to be
complete (Rerun's writer works in a thread: a full disk is only a line in its log there)."""
from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

from ..atomic import atomic_path
from ..errors import OutputError

# an .rrd stream ends with its footer: this magic and a 4-byte version (rerun-sdk 0.41's RRF2 files)
FOOTER_MAGIC = b"RRF2FOOT"


def check_rrd_complete(path: Path, name: str | Path) -> None:
    """The file ends with the footer Rerun writes last: anything the disk did not take is missing
    from its end, so a cut file fails here (``OutputError`` naming ``name``)."""
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        f.seek(max(0, size - 64))
        tail = f.read()
    if FOOTER_MAGIC not in tail[-16:]:
        raise OutputError(str(name), f"the .rrd is incomplete ({size} bytes, no footer at its end): the disk may be "
                                     "full")


_STUCK: list = []  # streams whose writer stopped (flush_watched)
FLUSH_STEP_S = 2.0  # the flush waited for this long at a time ...
STALL_S = 20.0  # ... and given up when the file has not grown for this long (Rerun's writer died: a full disk)


def _size(path: Path) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return -1


def flush_watched(stream, tmp: Path, name: str | Path, *, step_s: float = FLUSH_STEP_S, stall_s: float = STALL_S) -> None:
    """``stream.flush()`` that cannot hang: Rerun's file writer runs in a thread, and when the disk
    fills it may stop without a word, its flush then waiting for ever (a batch's comparison.rrd did).
    Waited for ``step_s`` at a time while the file grows; ``OutputError`` once it has not grown for
    ``stall_s``, or when the writer says it stopped."""
    last, since = _size(tmp), time.monotonic()
    while True:
        try:
            stream.flush(timeout_sec=step_s)
            return
        except RuntimeError as exc:  # a timeout, or "File-writer thread shut down prematurely" (a full disk)
            if "timeout" not in str(exc).lower() and "timed out" not in str(exc).lower():
                raise OutputError(str(name), f"could not be written ({exc}): the disk may be full") from None
        now, size = time.monotonic(), _size(tmp)
        if size != last:
            last, since = size, now
        elif now - since >= stall_s:
            import rerun as rr

            # the writer never ends: Rerun's exit handler and the stream's own __del__ (which
            # disconnects) would wait on it for ever - the stream is kept, the handler dropped
            # (``cli.entry`` ends the process without collecting it)
            _STUCK.append(stream)
            rr.unregister_shutdown()
            raise OutputError(str(name), f"could not be written: Rerun's writer stopped at {size} bytes and has not "
                                         f"written for {stall_s:g} s (the disk may be full)")


MIN_FREE_BYTES = 4 << 20  # an .rrd is not started on a disk with less free than this


def _check_room(tmp: Path, name: str | Path) -> None:
    """``OutputError`` before anything is written where the disk is (all but) full: Rerun writes the
    default blueprint (~250 kB) inside ``save()`` itself, and a disk that fills there makes ``save()``
    wait for ever (measured on a 128 kB tmpfs) - no watched flush can reach it."""
    import shutil

    try:
        free = shutil.disk_usage(tmp.parent).free
    except OSError:
        return
    if free < MIN_FREE_BYTES:
        raise OutputError(str(name), f"could not be written: {free} bytes free on its disk (an .rrd needs more; "
                                     "the disk may be full)")


@contextlib.contextmanager
def rrd_file(path: str | Path, stream, *, blueprint=None):
    """Everything sent to ``stream`` inside the block goes to ``path`` (atomically), flushed
    (``flush_watched``) and checked (``check_rrd_complete``) before it takes the final name."""
    with atomic_path(path) as tmp:
        _check_room(Path(tmp), path)
        stream.save(str(tmp), default_blueprint=blueprint)
        try:
            yield stream
            flush_watched(stream, Path(tmp), path)
        except RuntimeError as exc:  # rerun-sdk: "File-writer thread shut down prematurely" (a full disk)
            raise OutputError(str(path), f"could not be written ({exc}): the disk may be full") from None
        finally:
            if not any(s is stream for s in _STUCK):  # (a stuck writer's disconnect would wait for ever)
                with contextlib.suppress(RuntimeError):
                    stream.disconnect()
        check_rrd_complete(tmp, path)


def write_rrd(analysis, path: str | Path, *, log_signals: tuple[str, ...] = ("*",)) -> float:
    """One analyzed recording with its default layout; returns the seconds spent in Rerun. Long
    series go out a piece at a time (``send.SEND_CHUNK_SAMPLES``): memory stays bounded."""
    from .blueprint import for_analysis
    from .send import send_analysis
    from .sinks import new_stream

    t0 = time.perf_counter()
    with rrd_file(path, new_stream(analysis.recording.path), blueprint=for_analysis(analysis)) as stream:
        send_analysis(stream, analysis, log_signals=log_signals)
    return time.perf_counter() - t0
