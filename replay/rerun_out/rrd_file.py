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


@contextlib.contextmanager
def rrd_file(path: str | Path, stream, *, blueprint=None):
    """Everything sent to ``stream`` inside the block goes to ``path`` (atomically), flushed and
    checked (``check_rrd_complete``) before it takes the final name."""
    with atomic_path(path) as tmp:
        stream.save(str(tmp), default_blueprint=blueprint)
        try:
            yield stream
            stream.flush()
        except RuntimeError as exc:  # rerun-sdk: "File-writer thread shut down prematurely" (a full disk)
            raise OutputError(str(path), f"could not be written ({exc}): the disk may be full") from None
        finally:
            with contextlib.suppress(RuntimeError):  # said above, when it matters
                stream.disconnect()
        check_rrd_complete(tmp, path)


def write_rrd(analysis, path: str | Path) -> float:
    """One analyzed recording with its default layout; returns the seconds spent in Rerun. Long
    series go out a piece at a time (``send.SEND_CHUNK_SAMPLES``): memory stays bounded."""
    from .blueprint import for_analysis
    from .send import send_analysis
    from .sinks import new_stream

    t0 = time.perf_counter()
    with rrd_file(path, new_stream(analysis.recording.path), blueprint=for_analysis(analysis)) as stream:
        send_analysis(stream, analysis)
    return time.perf_counter() - t0
