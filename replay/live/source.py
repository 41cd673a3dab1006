"""The rig's bus: python-can's ``Bus`` (any interface it has), a ``Notifier`` feeding an ``Inbox``
(a ``BufferedReader`` that also hears the bus's errors) and the recorder, and the frames drained
from it in batches as ``RawFrames``, the decoders' layer 1."""
from __future__ import annotations

import operator
import queue
import time
from dataclasses import dataclass, field

import can
import numpy as np

from ...decoders.fast_can.common import RawFrames
from ..errors import BusError


@dataclass(frozen=True)
class BusOptions:
    """What opens the bus: python-can's interface, its channel, the bit rate and further ``can.Bus``
    keywords."""
    interface: str  # python-can's interface name (socketcan, pcan, vector, kvaser, udp_multicast, virtual, ...)
    channel: str
    bitrate: int | None = None
    options: dict = field(default_factory=dict)  # further keyword arguments of can.Bus (port=..., fd=...)

    @property
    def name(self) -> str:
        """The bus as messages name it: ``<interface>:<channel>``."""
        return f"{self.interface}:{self.channel}"

    @property
    def in_process_only(self) -> bool:
        """python-can's ``virtual`` bus: frames reach only buses of the same process."""
        return self.interface.lower() == "virtual"


IN_PROCESS_NOTE = ("note: python-can's 'virtual' bus carries frames only between buses of one process: "
                   "another `rigreplay play` or `live` does not hear it. Between processes use udp_multicast "
                   "(--channel 239.74.163.2) or socketcan on a vcan interface")


def _value(text: str):
    """A ``--bus-option`` value: a number or true/false when it reads as one, else the text."""
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_options(items) -> dict:
    """``KEY=VALUE`` items (``--bus-option``) as can.Bus keyword arguments."""
    from ...models.errors import ArgumentError

    out = {}
    for item in items or ():
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ArgumentError("--bus-option", f"expected KEY=VALUE, got {item!r}")
        out[key.strip()] = _value(value.strip())
    return out


def open_bus(opt: BusOptions, **extra):
    """``can.Bus`` for ``opt``; ``BusError`` naming the bus when python-can cannot open it."""
    import can

    kw = dict(opt.options) | extra
    if opt.bitrate is not None:
        kw["bitrate"] = opt.bitrate
    try:
        bus = can.Bus(interface=opt.interface, channel=opt.channel, **kw)
    except (can.CanError, ImportError, OSError, ValueError, TypeError) as exc:  # python-can's and its backends'
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BusError(opt.name, f"cannot open the bus: {first}") from None
    enlarge_receive_buffer(bus)
    return bus


RECEIVE_BUFFER_BYTES = 4 << 20  # asked of a socket-based bus (the system caps it at net.core.rmem_max)


def enlarge_receive_buffer(bus, size: int = RECEIVE_BUFFER_BYTES) -> None:
    """A bus on a socket (socketcan, udp_multicast: ``Bus.fileno()``) gets a receive buffer that
    holds a second or more of frames, so a busy moment of the session drops none; best effort."""
    import contextlib
    import os
    import socket

    with contextlib.suppress(Exception):  # no socket (virtual, vendor drivers), or not allowed
        fd = bus.fileno()
        if isinstance(fd, int) and fd >= 0:
            with socket.socket(fileno=os.dup(fd)) as s:
                if s.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) < size:
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)


DRAIN_POLL_S = 0.02  # while a tick's frames arrive, the stop and the bus's error are looked at this often


class Inbox(can.BufferedReader):
    """python-can's ``BufferedReader`` that also keeps the bus's error (``on_error``): the
    Notifier's thread reports it here, and the session ends cleanly on it."""

    def __init__(self):
        super().__init__()
        self.error: BaseException | None = None
        self.error_at_s: float | None = None  # wall clock
        self._errors = 0

    def on_error(self, exc: Exception) -> None:
        """Keeps the Notifier's first error of the bus (and when, wall clock) for the session to end on;
        slows the thread down when the bus keeps failing."""
        if self.error is None:
            self.error, self.error_at_s = exc, time.time()
        self._errors += 1
        if self._errors > 1:  # the bus keeps failing until the session stops the Notifier: do not spin
            time.sleep(0.01)

    def drain(self, until_monotonic: float, *, stop=None) -> list:
        """Every frame that arrived by ``until_monotonic`` (earlier when the bus fails or ``stop()``)."""
        while time.monotonic() < until_monotonic and self.error is None and not (stop is not None and stop()):
            time.sleep(min(DRAIN_POLL_S, max(0.0, until_monotonic - time.monotonic())))
        out = []
        get = self.buffer.get_nowait
        try:
            while True:
                out.append(get())
        except queue.Empty:
            return out


class DirectInbox:
    """The bus read in the session's own thread (no Notifier): ``drain`` sleeps until the tick's
    end, then takes every frame waiting in the interface's queue (a socket's receive buffer, each
    frame stamped on arrival) by ``bus.recv(0)``, and hands them to the listeners: the recorder
    takes the tick's frames as one batch (``on_messages``: no wrapper call per frame), any other
    listener each frame as it comes. One thread: no frame crosses a queue, no lock is taken per frame, the interpreter
    never switches threads per frame (python-can's Notifier thread, at 4 kHz, did: most of what the
    receive cost beyond the bus's own ``recv``). And one wake-up a tick, not one a frame: a
    ``recv`` that waited for each frame as it came woke the process 4000 times a second, which at
    4 kHz cost more than the frames' own reading (receive and recorder alone: 17 % of a core waiting
    per frame, 5.6 % read in bursts). The frames are the same, as is their latency (a tick's frames
    waited for its end either way), but the reading of the tick's frames, ~3 ms at 4 kHz. A bus
    error ends the session as the Notifier's does."""

    def __init__(self, bus, listeners=()):
        # a listener that takes a batch (the recorder: ``on_messages``) gets the tick's frames at once
        # after they are read, in order; any other each frame as it comes
        self.bus = bus
        self.batched = [lst.on_messages for lst in listeners if hasattr(lst, "on_messages")]
        self.listeners = [lst.on_message_received for lst in listeners if not hasattr(lst, "on_messages")]
        self.error: BaseException | None = None
        self.error_at_s: float | None = None

    def drain(self, until_monotonic: float, *, stop=None) -> list:
        """Every frame that arrived by ``until_monotonic`` (earlier when ``stop()``); called at or
        past it (the last batch), those already waiting."""
        clock = time.monotonic
        while (left := until_monotonic - clock()) > 0 and not (stop is not None and stop()):
            time.sleep(min(left, DRAIN_POLL_S))
        out = []
        recv, listeners = self.bus.recv, self.listeners
        while self.error is None and len(out) < MAX_FRAMES:
            try:
                m = recv(0.0)
            except (can.CanError, OSError, ValueError) as exc:  # the interface's error, or a bus shut down
                self.error, self.error_at_s = exc, time.time()
                break
            if m is None:
                break
            out.append(m)
            for on in listeners:
                on(m)
        for on in self.batched:
            on(out)
        return out


MAX_FRAMES = 1 << 18  # a batch holds at most this many frames (the last one, of those waiting)


# name -> operator.attrgetter of a Message's fields
_FIELDS = {k: operator.attrgetter(k) for k in ("timestamp", "arbitration_id", "is_extended_id", "is_fd",
                                               "is_remote_frame", "is_error_frame", "dlc", "data")}


def raw_frames(msgs) -> RawFrames:
    """python-can Messages as ``RawFrames`` (what the decoders' SignalDecoder takes): each header
    field read in one pass straight into its array (``attrgetter`` and ``np.fromiter``: no Python
    frame, no tuple, per message)."""
    n = len(msgs)

    def field(name: str, dtype) -> np.ndarray:
        return np.fromiter(map(_FIELDS[name], msgs), dtype, n)

    data = list(map(bytes, map(_FIELDS["data"], msgs)))
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(np.fromiter(map(len, data), np.int64, n), out=offsets[1:])
    return RawFrames(
        t_s=field("timestamp", np.float64), channel_code=np.zeros(n, np.int64), channel_names=(None,),
        arbitration_id=field("arbitration_id", np.uint32), is_extended_id=field("is_extended_id", np.bool_),
        is_fd=field("is_fd", np.bool_), is_remote_frame=field("is_remote_frame", np.bool_),
        is_error_frame=field("is_error_frame", np.bool_), dlc=field("dlc", np.uint8),
        payload=np.frombuffer(b"".join(data), np.uint8).copy() if n else np.zeros(0, np.uint8),
        offsets=offsets)
