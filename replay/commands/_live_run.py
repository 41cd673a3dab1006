"""The steps of ``rigreplay live``: open the bus, the recorder and the viewer's sink, run the
session until it is stopped, close everything cleanly, say what happened."""
from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time

import numpy as np


RRD_SIGNALS_EVERY_S = 1.0  # an .rrd (no one watching) gets the samples a second at a time: fewer chunks to index


class Latency:
    """Frame-to-viewer latency: per frame, the time its samples were flushed to the viewer's sink
    less its bus timestamp (meaningful where the interface stamps frames with the wall clock:
    udp_multicast, virtual, socketcan), in a 1 ms histogram (bounded memory)."""

    def __init__(self, top_s: float = 10.0):
        self.counts = np.zeros(int(top_s * 1000) + 1, np.int64)

    def add(self, bus_t_s, now_s: float) -> None:
        """Counts the latency of each frame of a flush: ``now_s`` less its bus time ``bus_t_s`` (s), in 1 ms bins."""
        if bus_t_s is not None and bus_t_s.size:
            ms = np.clip(((now_s - bus_t_s) * 1000).astype(np.int64), 0, self.counts.size - 1)
            self.counts += np.bincount(ms, minlength=self.counts.size)

    def percentile_ms(self, q: float) -> float | None:
        """The ``q`` th percentile of the latencies counted (ms, the bin's upper edge), None before any."""
        n = int(self.counts.sum())
        if not n:
            return None
        return float(np.searchsorted(np.cumsum(self.counts), q / 100 * n) + 1)  # the bin's upper edge


def _event_line(e) -> str:
    from ..analysis.result import measured_text, model_text

    return (f"event {e.event}: lock t = {e.t_lock_s:.3f} s at {e.v_lock_mps:.2f} m/s, drum stopped "
            f"{'at t = %.3f s' % e.t_stop_s if e.t_stop_s is not None else '(not: the data ended first)'}; "
            f"v* measured {measured_text(e)} [{e.v_star_measured_status}], model {model_text(e)}")


@contextlib.contextmanager
def _stop_on_signals():
    """SIGTERM and Ctrl-C ask the session to stop (it closes what it writes); a second one
    interrupts at once."""
    stop = threading.Event()

    def ask(signum, frame):
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    old = {s: signal.signal(s, ask) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _sink(args, stream, blueprint):
    """The viewer's end as a context: an .rrd written atomically, a viewer, or none."""
    from ..rerun_out.rrd_file import rrd_file
    from ..rerun_out.sinks import VIEWER_SINKS, stop_server

    if args.rrd is not None:
        return rrd_file(args.rrd, stream, blueprint=blueprint)

    @contextlib.contextmanager
    def viewer():
        server = spawned = None
        if args.serve_web:
            _, _, server = VIEWER_SINKS["serve-web"](
                stream, blueprint, open_browser=not args.no_browser, web_port=args.web_port, grpc_port=args.grpc_port,
                bind=args.bind, announce=lambda page, url: print(f"serving the web viewer: open {page}", flush=True))
        elif args.connect is not None:
            VIEWER_SINKS["connect"](stream, blueprint, url=args.connect or None)
        elif not args.no_viewer:
            spawned = VIEWER_SINKS["spawn"](stream, blueprint)
        try:
            yield stream
            if spawned is not None:
                spawned.flush(stream)  # never waits on a viewer that has exited
            else:
                stream.flush()
        finally:
            if server is not None:
                stop_server(server)

    return viewer()


def run_live(args) -> int:
    """``live``: opens the bus, the recorder and the viewer's sink, runs the session until it is
    stopped and says what happened; exit status 0, ``BusError`` if the bus went away."""
    from ...decoders.can_signals import load_dbc
    from ...decoders.channels import load_map
    from ...models import load_rig, load_tire
    from ..errors import OutputError
    from ..live.recorder import Recorder, check_record_path
    from ..live.source import IN_PROCESS_NOTE, BusError, BusOptions, open_bus, parse_options
    from ..rerun_out.live_bus import live_blueprint
    from ..rerun_out.sinks import check_can_spawn, new_stream, warn_if_public

    if args.rrd is not None and args.rrd.suffix.lower() != ".rrd":
        raise OutputError(str(args.rrd), "the output must be an .rrd file")
    if args.record is not None:
        check_record_path(args.record)
    if args.rrd is None and not args.serve_web and args.connect is None and not args.no_viewer:
        check_can_spawn()  # before the bus is opened
    if args.rrd is None and args.serve_web:
        warn_if_public(args.bind)
    tire, rig = load_tire(args.tire), load_rig(args.rig)
    db, cmap = load_dbc(args.dbc), load_map(args.channels)
    opt = BusOptions(args.interface, args.channel, args.bitrate, parse_options(args.bus_option))
    if opt.in_process_only:
        print(IN_PROCESS_NOTE, file=sys.stderr)
    with _stop_on_signals() as stop:
        bus = open_bus(opt)
        try:
            recorder = Recorder(args.record, manifest=_record_manifest(args, tire, rig)) if args.record is not None else None
            stream = new_stream(opt.name)
            with _sink(args, stream, live_blueprint()) as sink:  # the live tab from the viewer's start
                session, end, latency = _session(args, sink, bus, recorder, db, cmap, tire, rig, opt, stop)
        finally:
            bus.shutdown()
    return _report(args, session, end, latency, opt, BusError)


def _record_manifest(args, tire, rig) -> dict:
    """What the recording's manifest names: the session's tire, rig and DBC (absolute paths: the
    recording may be moved on its own)."""
    from pathlib import Path

    return {"tire": tire.name, "rig": rig.name, "tire_file": str(Path(args.tire).resolve()),
            "rig_file": str(Path(args.rig).resolve()), "dbc": str(Path(args.dbc).resolve())}


def _session(args, stream, bus, recorder, db, cmap, tire, rig, opt, stop):
    from ..live.run import run_bus
    from ..live.session import LiveOptions, LiveSession
    from ..live.window import Window
    from ..rerun_out.live_bus import LiveSender

    source = str(args.record) if args.record is not None else opt.name
    inputs = tuple(str(p) for p in (args.dbc, args.channels) if p is not None)
    every_s = RRD_SIGNALS_EVERY_S if args.rrd is not None else 0.0
    session = LiveSession(Window(db, cmap, source=source, inputs=inputs), tire, rig,
                          LiveOptions(workers=min(args.workers, 1), show_s=every_s + 0.3,
                                      receive=args.receive))
    sender = LiveSender(stream, tire, rig, analysis=session.analysis, signals_every_s=every_s)
    latency = Latency()
    part = recorder.part.name if recorder is not None else ""
    print(f"listening on {opt.name}" + (f", recording to {args.record} (as {part} until it stops)" if part else "")
          + " (Ctrl-C or SIGTERM to stop)", flush=True)

    def on_tick(t):
        sender.tick(t)
        stream.flush()
        latency.add(t.bus_t_s, time.time())
        for ev in t.opened:
            print(f"event {ev.index}: wheel locked at t = {ev.t_lock_s:.3f} s, {ev.v_lock_mps:.2f} m/s", flush=True)
        for f in t.finished:
            print(_event_line(f.analysis.summary()), flush=True)

    try:
        end = run_bus(bus, session, on_tick=on_tick, stop=stop.is_set, recorder=recorder,
                      idle_stop_s=args.idle_stop, duration_s=args.duration)
    finally:
        sender.close()
    return session, end, latency


def _report(args, session, end, latency, opt, bus_error) -> int:

    from ..analysis.result import to_json
    from ..serialise import dumps

    a = session.result()
    kept = f"; {end.frames} frames recorded in {args.record}" if args.record is not None else ""
    if end.frames == 0 and opt.in_process_only:
        kept += " (a virtual bus hears only its own process: see the note above)"
    print(f"stopped ({end.reason}) after {end.frames} frames"
          + (f", the last at t = {end.t_last_s:.3f} s" if end.t_last_s is not None else "") + kept, file=sys.stderr)
    if args.json and a is not None:
        print(dumps(to_json(a)))
    if args.stats:
        p50, p99 = latency.percentile_ms(50), latency.percentile_ms(99)
        print(f"stats: {end.frames} frames, frame-to-viewer latency p50 {p50} ms, p99 {p99} ms", file=sys.stderr)
    if end.reason == "bus error":
        where = "" if end.t_last_s is None else f" after the frame at t = {end.t_last_s:.3f} s ({_iso(end.t_last_epoch_s)})"
        mid = "" if end.open_event is None else (f", mid-event {end.open_index} (locked at t = "
                                                 f"{end.open_event.t_lock_s:.3f} s; analyzed as the data stand)")
        raise bus_error(opt.name, f"the bus went away{where}{mid}: {end.error}{kept}")
    return 0


def _iso(epoch_s: float | None) -> str:
    from datetime import datetime, timezone

    if epoch_s is None or not 1e8 < epoch_s < 1e10:
        return "bus time"
    return datetime.fromtimestamp(epoch_s, timezone.utc).isoformat(timespec="milliseconds")
