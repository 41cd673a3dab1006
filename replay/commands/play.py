"""``rigreplay play``: a log's frames sent onto a CAN bus at the log's own timing."""
from __future__ import annotations

import argparse

from . import _types as T
from .live import add_bus_arguments

HELP = "send a log's CAN frames onto a bus at the log's timing (a replay source for live, tests, demos)"
DESCRIPTION = """\
Read a CAN log (every format analyze reads, and an MCAP file's raw CAN frames) and send its
frames onto a python-can bus at their recorded spacing (python-can's MessageSync), --pace X
times as fast (0: as fast as the bus takes them). Ctrl-C or SIGTERM stops it. Whether a
receiver sees the log's timestamps or its own clock's is the interface's: udp_multicast and
socketcan stamp frames on arrival; the virtual bus keeps the sender's with
--bus-option preserve_timestamps=true.

examples:
  rigreplay play sample_logs/tire2_v10.blf --interface udp_multicast --channel 239.74.163.2
  rigreplay play sample_logs/tire2_two_events.blf --interface socketcan --channel vcan0 --pace 2
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``play``: the log, the bus, ``--pace`` and ``--loop``."""
    p.add_argument("log", type=T.log_path, metavar="LOG", help="a CAN log (.blf .asc .log .trc .csv .mf4 ...) or an "
                                                               "MCAP file of raw CAN frames")
    add_bus_arguments(p)
    p.add_argument("--pace", type=T.non_negative, default=1.0, metavar="X",
                   help="X times the log's own speed (default 1; 0: as fast as possible)")
    p.add_argument("--loop", type=T.whole_positive, default=1, metavar="N", help="play the log N times over")


def run(args: argparse.Namespace) -> int:
    """``play``: sends the log's frames onto the bus at its timing (times ``--pace``); exit status 0,
    130 when interrupted."""
    import signal
    import sys
    import threading

    from ..live.play import play
    from ..logs import open_log
    from ..live.source import IN_PROCESS_NOTE, BusOptions, open_bus, parse_options

    stop = threading.Event()
    old = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    opt = BusOptions(args.interface, args.channel, args.bitrate, parse_options(args.bus_option))
    bus = open_bus(opt)
    try:
        end = play(open_log(args.log).messages(loops=args.loop), bus, pace=args.pace, stop=stop.is_set)
    except KeyboardInterrupt:
        print("stopped (interrupted)")
        return 130
    finally:
        bus.shutdown()
        signal.signal(signal.SIGTERM, old)
    print(f"sent {end.frames} frames from {args.log} on {opt.name} in {end.seconds:.2f} s"
          f" (at most {1e3 * end.late_s:.1f} ms behind the log's timing)"
          + ("; no other process heard them" if opt.in_process_only else ""))
    if opt.in_process_only:
        print(IN_PROCESS_NOTE, file=sys.stderr)
    return 0
