"""python-can's messages as the frame table's columns (decoders/can_frames.py reads a log through
python-can where no faster reader takes it): one message a row; a message with more data than
any CAN frame holds (a garbage line read as a 10 MB payload) left out, counted in a warning."""
from __future__ import annotations

import polars as pl

from .notes import note

MAX_DATA_BYTES = 64  # CAN FD's largest frame


def frame_of(cols: dict, path, schema: dict) -> pl.DataFrame:
    """The columns as a frame table (``schema``: can_frames.FRAME_SCHEMA), the frames left out said."""
    over = cols.pop("_oversize", [0])[0]
    if over:
        from .can_frames import TruncatedLogWarning  # (can_frames imports this module)

        note(f"{path}: {over} frame(s) with more than {MAX_DATA_BYTES} data bytes (not CAN frames) left out",
             TruncatedLogWarning, stacklevel=3)
    return pl.DataFrame(cols, schema=schema)


def append_message(cols: dict, m) -> None:
    """One python-can message onto the columns (or counted as left out)."""
    if m.dlc > MAX_DATA_BYTES or len(m.data) > MAX_DATA_BYTES:
        cols.setdefault("_oversize", [0])[0] += 1
        return
    cols["t_s"].append(m.timestamp)
    cols["channel"].append(None if m.channel is None else str(m.channel))
    cols["arbitration_id"].append(m.arbitration_id)
    cols["is_extended_id"].append(m.is_extended_id)
    cols["is_fd"].append(m.is_fd)
    cols["is_remote_frame"].append(m.is_remote_frame)
    cols["is_error_frame"].append(m.is_error_frame)
    cols["dlc"].append(m.dlc)
    cols["payload"].append(bytes(m.data))
