"""``rigreplay live``: the analysis of a braking test while it runs, from the rig's CAN bus."""
from __future__ import annotations

import argparse
from pathlib import Path

from . import _types as T

HELP = "watch a test live from the rig's CAN bus: signals, events, sigma and v* as the data arrive"
DESCRIPTION = """\
Listen on a CAN bus (python-can: any interface it has, e.g. socketcan, pcan, vector, kvaser,
udp_multicast, virtual), decode the frames with the DBC a batch at a time, find the braking
events as they happen (brake apply, lock, drum stop), run the model beside each from the hub's
rest, and show the growth rate sigma(t), sigma(v) and v* (status and interval) updated as data
arrive; when the drum stops, the event's full result (the same analysis as `analyze` of the
recorded file) and the summary. Same entities and layout as `export`.

--record OUT.blf|.asc|.log|.mf4|.trc|.csv keeps the bus's frames (python-can's writers); --rrd
OUT.rrd keeps what the viewer was sent. Both are closed cleanly, under their final name, on
Ctrl-C, SIGTERM, a bus error, --idle-stop or --duration (docs/live.md: what a SIGKILL leaves).
A bus that fails exits 1 after saying where it stopped.

examples:
  rigreplay live --interface socketcan --channel can0 --dbc rig.dbc --tire t.toml --rig r.toml --record run.blf
  rigreplay live --interface udp_multicast --channel 239.74.163.2 --dbc sample_logs/rig.dbc \\
      --tire sample_logs/tires/tire2.toml --rig sample_logs/rig.toml --serve-web
  (and in another shell: rigreplay play sample_logs/tire2_v10.blf --interface udp_multicast --channel 239.74.163.2)
"""


def add_bus_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments that open a CAN bus: ``--interface``, ``--channel``, ``--bitrate``, ``--bus-option``."""
    p.add_argument("--interface", required=True, metavar="I", help="python-can interface (socketcan, pcan, vector, "
                                                                   "kvaser, udp_multicast, virtual, ...)")
    p.add_argument("--channel", required=True, metavar="C", help="the interface's channel (can0, PCAN_USBBUS1, ...)")
    p.add_argument("--bitrate", type=T.whole_positive, metavar="B", help="bit rate, bit/s (interfaces that set it)")
    p.add_argument("--bus-option", action="append", default=[], metavar="KEY=VALUE",
                   help="a further keyword of python-can's Bus (repeatable: port=43113, fd=true, ...)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``live``: the bus, the DBC, map, tire and rig files, ``--record``, where to show it, when to
    stop, the workers and what to print at the end."""
    add_bus_arguments(p)
    p.add_argument("--dbc", type=Path, required=True, metavar="DBC", help="the rig's CAN database")
    p.add_argument("--channels", type=Path, metavar="MAP.toml", help="channel map (default: the sample rig's)")
    p.add_argument("--tire", type=Path, required=True, metavar="TIRE.toml", help="tire parameters")
    p.add_argument("--rig", type=Path, required=True, metavar="RIG.toml", help="rig parameters")
    p.add_argument("--record", type=Path, metavar="OUT.blf", help="record the bus (.blf .asc .log .mf4 .trc .csv)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--connect", metavar="URL", nargs="?", const="", default=None, type=T.viewer_url,
                       help="stream to a running viewer (default URL: rerun's default local viewer)")
    where.add_argument("--serve-web", action="store_true", help="serve the web viewer (on 127.0.0.1 unless --bind)")
    where.add_argument("--rrd", type=Path, metavar="OUT.rrd", help="write what is shown to an .rrd (no viewer)")
    where.add_argument("--no-viewer", action="store_true", help="no viewer and no .rrd: the text summary only")
    p.add_argument("--no-browser", action="store_true", help="with --serve-web: do not open a browser")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDR", help="with --serve-web: the address to listen on")
    p.add_argument("--web-port", type=T.port, default=None, help="with --serve-web: the web viewer's port")
    p.add_argument("--grpc-port", type=T.port, default=None, help="with --serve-web: the data server's port")
    p.add_argument("--idle-stop", type=T.positive, metavar="S", help="stop when no frame came for S seconds")
    p.add_argument("--duration", type=T.positive, metavar="S", help="stop after S seconds")
    p.add_argument("--workers", type=T.natural, default=1, metavar="N",
                   help="analysis worker processes, 0 or 1 (default 1; 0: in the session's process)")
    p.add_argument("--receive", choices=("direct", "notifier"), default="direct",
                   help="read the bus in the session's thread, a burst a tick (default), or by python-can's "
                        "Notifier thread")
    p.add_argument("--json", action="store_true", help="print the result as JSON at the end (as analyze --json)")
    p.add_argument("--stats", action="store_true", help="print frames, frame-to-viewer latency p50/p99 at the end")


def run(args: argparse.Namespace) -> int:
    """``live``: the analysis while the test runs (``_live_run.run_live``); its exit status."""
    from ._live_run import run_live

    return run_live(args)
