"""A log's frames sent onto a bus at the log's own timing (python-can's ``MessageSync``), ``pace``
times as fast: the replay source for tests and demos (``rigreplay play``). The frames are read by
the decoders' own readers (every format ``analyze`` reads, a cut log up to where it breaks off,
an MCAP file's raw CAN frames) and go out as python-can Messages; whether the receiver sees the
log's timestamps or its own clock's is the interface's (the ``virtual`` bus keeps the sender's
with ``preserve_timestamps=True``)."""
from __future__ import annotations

import collections
import itertools
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np

from ...decoders.raw_log import frame_batches
from .source import BusError


def log_messages(path: str | Path, *, loops: int = 1, fmt=None) -> Iterator[can.Message]:
    """The log's frames as Messages, ``loops`` times over (each pass shifted by the log's length
    and a frame period, so the times go on); ``fmt``: the log's ``LogFormat`` where the caller
    found it (else from its name)."""
    path = Path(path)
    shift = 0.0
    for _ in range(max(1, loops)):
        t_first = t_last = None
        for b in frame_batches(path, fmt=fmt):
            for i in range(b.t_s.size):
                t = float(b.t_s[i])
                t_first = t if t_first is None else t_first
                t_last = t
                data = bytes(b.payload[b.offsets[i]:b.offsets[i + 1]])
                yield can.Message(timestamp=t + shift, arbitration_id=int(b.arbitration_id[i]),
                                  is_extended_id=bool(b.is_extended_id[i]), is_remote_frame=bool(b.is_remote_frame[i]),
                                  is_error_frame=bool(b.is_error_frame[i]), is_fd=bool(b.is_fd[i]),
                                  dlc=int(b.dlc[i]), data=data)
        if t_first is None:
            return
        shift += (t_last - t_first) + 0.001


@dataclass(frozen=True)
class PlayEnd:
    """What ``play`` sent: the frames, the wall-clock seconds it took and how far it fell behind (s)."""
    frames: int
    seconds: float  # wall clock
    late_s: float  # how far the sending fell behind the log's timing at most


def play(messages: Iterable[can.Message], bus, *, pace: float = 1.0, stop=lambda: False,
         sent=None) -> PlayEnd:
    """Send ``messages`` onto ``bus`` at their timestamps' spacing divided by ``pace`` (MessageSync;
    ``pace`` 0: as fast as the bus takes them). Each Message goes out with its own timestamp (the
    interface may re-stamp it). ``sent(msg)`` is told of each one sent."""
    originals: collections.deque = collections.deque()
    t0 = [None]

    def paced():
        for m in messages:
            if t0[0] is None:
                t0[0] = m.timestamp
            originals.append(m.timestamp)
            m.timestamp = t0[0] + (m.timestamp - t0[0]) / pace
            yield m

    source = paced() if pace > 0 else iter(messages)
    first = next(source, None)  # read before the clock starts: MessageSync times from its first step
    if first is None:
        return PlayEnd(0, 0.0, 0.0)
    n, late, start = 0, 0.0, time.perf_counter()
    sync = can.MessageSync(itertools.chain([first], source), timestamps=pace > 0, gap=0.0, skip=60.0)
    for m in sync:
        if pace > 0:
            due = m.timestamp - t0[0]
            late = max(late, time.perf_counter() - start - due)
            m.timestamp = originals.popleft()
        try:
            bus.send(m)
        except can.CanError as exc:
            raise BusError(str(getattr(bus, "channel_info", "bus")), f"sending frame {n + 1} failed: {exc}") from None
        n += 1
        if sent is not None:
            sent(m)
        if stop():
            break
    return PlayEnd(n, time.perf_counter() - start, float(np.float64(late)))
