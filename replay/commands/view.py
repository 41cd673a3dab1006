"""``rigreplay view``: the analysis of one log in a Rerun viewer."""
from __future__ import annotations

import argparse
import contextlib

from . import _types as T

from ._log_args import add_log_arguments, analyze_args, print_summary

HELP = "analyze a log and show it in the Rerun viewer (spawned, running, or in a browser)"
DESCRIPTION = """\
Show the measured signals beside the model, the growth rates and v* in a Rerun viewer:
by default a viewer is spawned (the `rerun` program from rerun-sdk 0.41); --connect URL
streams to a viewer that is already running (e.g. rerun+http://127.0.0.1:9876/proxy);
--serve-web serves the web viewer and keeps serving until Ctrl-C or SIGTERM (which end its
server too); a port that is taken is said before anything runs (--web-port, --grpc-port).

--pace X replays at X times wall-clock speed, chunk by chunk, with the growth rate
computed incrementally from the data seen so far, as if the rig were live (the final
zero-phase estimate and the model follow when each event ends).

examples:
  rigreplay view sample_logs/tire2_v10.blf
  rigreplay view sample_logs/tire2_v10.mcap --pace 1.0
  rigreplay view sample_logs/tire2_two_events.blf --serve-web
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``view``: the log's arguments, where the viewer is (spawned, ``--connect``, ``--serve-web``),
    ``--signals`` and ``--pace``."""
    add_log_arguments(p)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--connect", metavar="URL", nargs="?", const="", default=None, type=T.viewer_url,
                       help="stream to a running viewer (default URL: rerun's default local viewer)")
    where.add_argument("--serve-web", action="store_true", help="serve the web viewer (until Ctrl-C or SIGTERM)")
    p.add_argument("--no-browser", action="store_true", help="with --serve-web: do not open a browser")
    p.add_argument("--signals", action="append", metavar="PATTERN", help=T.SIGNALS_HELP)
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDR",
                   help="with --serve-web: the address to listen on (default 127.0.0.1, this machine only; "
                        "0.0.0.0 for every interface)")
    p.add_argument("--web-port", type=T.port, default=None, help="with --serve-web: the web viewer's port (default 9090)")
    p.add_argument("--grpc-port", type=T.port, default=None, help="with --serve-web: the data server's port (default 9876)")
    p.add_argument("--pace", type=T.non_negative, default=0.0, metavar="X",
                   help="replay at X times real time, incrementally (default 0: all at once)")


@contextlib.contextmanager
def stop_signals_interrupt():
    """While serving: SIGTERM and SIGHUP (a ``kill``, a closed terminal) raise KeyboardInterrupt,
    so they stop the served viewer the way Ctrl-C does (its server ended, exit 0) instead of
    ending this process with the server left running. The previous handlers come back after."""
    import signal

    def interrupt(signum, _frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def ignoring_stop_signals():
    """Within the block Ctrl-C, SIGTERM and SIGHUP are ignored (a served viewer's shutdown runs to its end)."""
    import signal

    sigs = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in sigs}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def run(args: argparse.Namespace) -> int:
    """``view``: analyzes the log, prints its summary and shows it in the viewer; exit status 0
    (``ArgumentError`` for a negative ``--pace``)."""
    from ...models.errors import ArgumentError
    from ..rerun_out.blueprint import for_analysis
    from ..rerun_out.sinks import check_can_spawn, check_web_ports, new_stream, warn_if_public

    if args.pace < 0:
        raise ArgumentError("--pace", f"must be >= 0, got {args.pace}")
    if args.serve_web:  # a taken port said before the analysis (and checked again as the server starts)
        check_web_ports(bind=args.bind, web_port=args.web_port, grpc_port=args.grpc_port)
        warn_if_public(args.bind)
    if not args.serve_web and args.connect is None:  # said before the analysis, not after it
        check_can_spawn()
    analysis, _ = analyze_args(args)
    print_summary(analysis)
    stream = new_stream(analysis.recording.path)
    bp = for_analysis(analysis)
    with contextlib.ExitStack() as on_exit:
        if args.serve_web:
            on_exit.enter_context(stop_signals_interrupt())
        return _show(args, analysis, stream, bp)


def _show(args, analysis, stream, bp) -> int:
    """Send the analysis to the viewer ``args`` asks for (served until interrupted with --serve-web)."""
    import time

    from tqdm import tqdm

    from ..errors import ReplayError
    from ..rerun_out.live import replay_live
    from ..rerun_out.send import send_analysis
    from ..rerun_out.sinks import VIEWER_SINKS, stop_server

    server = spawned = None
    try:
        if args.serve_web:
            def announce(page, url):
                print(f"serving the web viewer: open {page}\n(data at {url}; Ctrl-C to stop)", flush=True)

            _, _, server = VIEWER_SINKS["serve-web"](stream, bp, open_browser=not args.no_browser, web_port=args.web_port,
                                              grpc_port=args.grpc_port, bind=args.bind, announce=announce)
        elif args.connect is not None:
            VIEWER_SINKS["connect"](stream, bp, url=args.connect or None)
        else:
            spawned = VIEWER_SINKS["spawn"](stream, bp)
        if args.pace > 0:
            with tqdm(total=round(analysis.recording.duration_s, 2), unit="s log", desc="live replay") as bar:
                def progress(now, _end):
                    bar.update(round(now, 2) - bar.n)
                replay_live(stream, analysis, pace=args.pace, progress=progress)
        else:
            send_analysis(stream, analysis, log_signals=T.signal_patterns(args.signals))
        if spawned is not None:
            spawned.flush(stream)  # never waits on a viewer that has exited
        else:
            stream.flush()
        while args.serve_web:  # serve until Ctrl-C
            time.sleep(1)
    except KeyboardInterrupt:
        if not args.serve_web:
            raise
        # Ctrl-C is how a served viewer is stopped, whenever it comes: not an error
    except (RuntimeError, ConnectionError) as exc:  # nobody listening at the viewer's address
        if "connect" not in str(exc) and "listens" not in str(exc):
            raise
        where = args.connect or "rerun+http://127.0.0.1:9876/proxy"
        raise ReplayError(where, f"could not reach a Rerun viewer ({str(exc).splitlines()[0]}); is one running"
                                 f"{'' if args.connect is not None else ' (the spawned one needs a display)'}? "
                                 f"`rigreplay export LOG -o OUT.rrd` needs none") from None
    finally:
        if server is not None:
            with ignoring_stop_signals():  # a second Ctrl-C or kill does not cut the shutdown short
                stop_server(server, stream=stream)
    return 0
