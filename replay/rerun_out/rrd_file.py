"""Recordings written to .rrd files: under their final name only once complete."""
from __future__ import annotations

import contextlib
import time
from pathlib import Path

from ..atomic import atomic_path


@contextlib.contextmanager
def rrd_file(path: str | Path, stream, *, blueprint=None):
    """Everything sent to ``stream`` inside the block goes to ``path`` (atomically)."""
    with atomic_path(path) as tmp:
        stream.save(str(tmp), default_blueprint=blueprint)
        try:
            yield stream
            stream.flush()
        finally:
            stream.disconnect()


def write_rrd(analysis, path: str | Path) -> float:
    """One analysed recording with its default layout; returns the seconds spent in Rerun."""
    from .blueprint import for_analysis
    from .send import send_analysis
    from .sinks import new_stream

    t0 = time.perf_counter()
    with rrd_file(path, new_stream(analysis.recording.path), blueprint=for_analysis(analysis)) as stream:
        send_analysis(stream, analysis)
    return time.perf_counter() - t0
