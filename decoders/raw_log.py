"""The raw CAN frames of a log of either family, a batch at a time (``RawFrames``): what
``decode --table frames`` writes and ``play`` sends. A CAN log a group of containers at a time
(``can_frames.iter_frames``: bounded memory), an MCAP its CAN frames in one batch; an MCAP of
decoded messages has none: ``DecodeError``. One reader per family, named by its record
(``formats.FAMILIES``): the callers know no family."""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from .errors import DecodeError
from .formats import LogFormat, format_of


def can_frame_batches(path: Path, fmt: LogFormat) -> Iterator:
    """A CAN log's frames (``can_frames.iter_frames``)."""
    from .can_frames import iter_frames

    return iter_frames(path, fmt=fmt)


def mcap_frame_batches(path: Path, fmt: LogFormat) -> Iterator:
    """An MCAP's CAN frames in one batch; ``DecodeError`` when it has none."""
    from .can_frames import raw_from_frame
    from .mcap_log import read_mcap

    table = read_mcap(path).can_frames
    if table is None or not table.height:
        raise DecodeError(str(path), "holds no raw CAN frames (an MCAP of decoded messages)")
    return iter([raw_from_frame(table)])


def frame_batches(path: str | Path, *, fmt: LogFormat | None = None) -> Iterator:
    """The log's raw CAN frames as ``RawFrames`` batches in log order (see the module doc);
    ``fmt``: the log's format where the caller found it (else from its name)."""
    path = Path(path)
    fmt = fmt or format_of(path)
    return fmt.record.function("frames")(path, fmt)
