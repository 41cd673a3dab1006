"""The live session under a rig's load (issue #26): a player process sends a 4 kHz CAN stream over
python-can's udp_multicast (the sample test tire2_v10.blf looped, ring 1 kHz + hub, drum, load,
brake and status: 1.9 kHz, and other traffic the DBC does not know to make up 4 kHz), and this
process runs ``rigreplay live``'s session on it (recording a BLF, writing an .rrd, one analysis
worker process), for ``--minutes`` (10 by default; ``--quick``: 1).

Reported:
- frame-to-viewer latency p50 / p99: per frame, the time its samples were flushed to the .rrd sink
  less its bus timestamp (udp_multicast stamps a frame when the socket receives it);
- CPU: this process (user + sys, ``resource``) and the worker (``/proc/<pid>/stat``), as % of one
  core over the run, and per minute;
- RSS of this process and of the worker at the start (after the first minute's warm-up) and end;
- frames sent / received;
- v* first reported: for the first events, the time from the frame that made v* observable to the
  moment the session had it. "Made it observable", two ways (the data ends scanned in 20 ms steps on
  the event's recorded data, the same estimator): *first*, the earliest data end T at which the
  estimate on the data up to T gives a v*; *held*, the earliest T from which every estimate for
  HOLD_S more gives one (a v* that came and went between data ends 20 ms apart, which a session
  estimating every 0.1 s saw only by chance, was mostly a turn at the data's lowest speeds that the
  data did not yet show the regrowth of: since the estimator asks for that, first and held mostly
  agree). Targets: latency p99 <= 100 ms,
  CPU < 25 % of one core, flat memory, first v* <= 0.5 s.

``--gap-s G`` puts G s of rolling at speed (the log's first 3 s, repeated) between the tests
(default 0: a braking event every 6.6 s, the heaviest case).

Usage: python bench/bench_live.py [--minutes M | --quick] [--gap-s G] [--events N]
"""
from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
S = ROOT / "sample_logs"
GROUP, PORT = "239.74.163.21", 43921
RATE_HZ = 4000.0
HOLD_S = 0.2  # "held": v* on every data end for this long (two of the session's estimate intervals)


def stream(minutes: float, gap_s: float):
    """The player's frames: the sample test looped (with ``gap_s`` of rolling between), and filler
    frames (ids 0x300-0x30F, not in the DBC) to make RATE_HZ in all."""
    import can

    from rigreplay.replay.live.play import log_messages

    base = list(log_messages(S / "tire2_v10.blf"))
    t0 = base[0].timestamp
    span = base[-1].timestamp - t0 + 0.001
    rolling = [m for m in base if m.timestamp - t0 < 3.0]
    log_rate = len(base) / span
    filler_dt = 1.0 / max(RATE_HZ - log_rate, 1.0)
    end_s, shift, k = minutes * 60.0, 0.0, 0
    next_fill = 0.0
    while shift < end_s:
        passes = [rolling] * int(np.ceil(gap_s / 3.0)) + [base]
        for seg in passes:
            seg_span = (seg[-1].timestamp - t0) + 0.001
            for m in seg:
                t = m.timestamp - t0 + shift
                while next_fill < t:
                    k += 1
                    yield can.Message(timestamp=next_fill, arbitration_id=0x300 + k % 16, is_extended_id=False,
                                      data=k.to_bytes(8, "little"))
                    next_fill += filler_dt
                yield can.Message(timestamp=t, arbitration_id=m.arbitration_id, is_extended_id=m.is_extended_id,
                                  data=m.data, dlc=m.dlc)
            shift += seg_span
            if shift >= end_s:
                return


def player(minutes: float, gap_s: float) -> None:
    import can

    from rigreplay.replay.live.play import play

    with can.Bus(interface="udp_multicast", channel=GROUP, port=PORT) as bus:
        end = play(stream(minutes, gap_s), bus, pace=1.0)
    print(json.dumps({"sent": end.frames, "seconds": end.seconds, "late_s": end.late_s}), flush=True)


class Stages:
    """Per tick, the seconds in the session's step, the sender's tick and the flush (wall clock), and
    the main thread's CPU seconds in each (``cpu``: step, send, flush)."""

    def __init__(self):
        self.rows: list[tuple[float, float, float]] = []
        self.cpu = np.zeros(3)

    def add(self, *seconds: float, cpu=(0.0, 0.0, 0.0)) -> None:
        self.rows.append(seconds)
        self.cpu += cpu

    def text(self) -> str:
        a = 1e3 * np.array(self.rows)
        return ", ".join(f"{name} {np.percentile(a[:, k], 50):.1f} / {np.percentile(a[:, k], 99):.1f} / {a[:, k].max():.0f}"
                         for k, name in enumerate(("step", "send", "flush")))


def _proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _workers_cpu_s(pids) -> float:
    return sum(_proc_cpu_s(p) for p in pids)


@contextlib.contextmanager
def _sink(kind: str, tmp: Path, stream, blueprint):
    """An .rrd, or a headless gRPC server (the viewer's end without a window), the stream connected."""
    from rigreplay.replay.rerun_out.rrd_file import rrd_file
    from rigreplay.replay.rerun_out.sinks import viewer_executable

    if kind == "rrd":
        with rrd_file(tmp / "live.rrd", stream, blueprint=blueprint) as st:
            yield st
        return
    server = subprocess.Popen([viewer_executable(), "--serve-grpc", "--port", "9931", "--server-memory-limit", "300MB"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        time.sleep(2.0)
        stream.connect_grpc("rerun+http://127.0.0.1:9931/proxy", default_blueprint=blueprint)
        yield stream
        stream.flush()
    finally:
        os.killpg(server.pid, 15)
        server.wait(timeout=10)


def _threads_cpu_s() -> dict[int, float]:
    """This process's threads' CPU seconds (user + sys) by native id (/proc/self/task)."""
    out = {}
    for tid in os.listdir("/proc/self/task"):
        with contextlib.suppress(OSError):
            out[int(tid)] = _proc_cpu_s(f"self/task/{tid}")
    return out


def _thread_names() -> dict[int, str]:
    import threading

    return {t.native_id: t.name for t in threading.enumerate()}


def _rss_mb(pid: int | str = "self") -> float:
    return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _self_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def observable_at(f, tire, rig, opt) -> tuple[float | None, float | None]:
    """The earliest data end (20 ms steps) at which the estimate on the event's data gives a v*, and
    the earliest from which it gives one for HOLD_S on."""
    from rigreplay.replay.analysis.analyze import event_slice
    from rigreplay.replay.live import jobs

    ev, frame = f.analysis.event, f.recording.frame
    sl = event_slice(frame, ev, opt.oscillation)
    t = frame["t_s"].to_numpy()
    first, since = None, None
    for upto in range(sl.start + 100, sl.stop, 20):
        d = jobs.EventData(ev.index, *(frame[c].to_numpy()[sl.start:upto] for c in
                                      ("t_s", "ring_speed_radps", "dyno_speed_mps", "normal_load_n")),
                           float(max(ev.v_brake_mps or 0.0, ev.v_lock_mps)) + 0.5)
        end = float(t[upto - 1])
        if jobs.causal(tire, rig, opt, d).v_star.v_star_mps is None:
            since = None
            continue
        first = end if first is None else first
        since = end if since is None else since
        if end - since >= HOLD_S - 1e-9:
            return first, since
    return first, since


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--quick", action="store_true", help="1 minute")
    ap.add_argument("--gap-s", type=float, default=0.0)
    ap.add_argument("--events", type=int, default=5, help="events whose first v* delay is measured")
    ap.add_argument("--sink", choices=("grpc", "rrd"), default="grpc",
                    help="a headless viewer server (`rerun --serve-grpc`, default) or an .rrd file")
    ap.add_argument("--receive", choices=("direct", "notifier"), default="direct",
                    help="the bus read in the session's thread (default) or by python-can's Notifier thread")
    ap.add_argument("--profile", type=Path, help="cProfile the session's main thread on its CPU time (thread_time) "
                    "into this .pstats file")
    ap.add_argument("--player", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    minutes = 1.0 if args.quick else args.minutes
    if args.player:
        return player(minutes, args.gap_s)
    warnings.simplefilter("ignore")
    import can

    from rigreplay.decoders.can_signals import load_dbc
    from rigreplay.decoders.channels import load_map
    from rigreplay.models import load_rig, load_tire
    from rigreplay.replay.commands._live_run import Latency
    from rigreplay.replay.live.recorder import Recorder
    from rigreplay.replay.live.run import run_bus
    from rigreplay.replay.live.session import LiveOptions, LiveSession
    from rigreplay.replay.live.source import enlarge_receive_buffer
    from rigreplay.replay.live.window import Window
    from rigreplay.replay.rerun_out.blueprint import Layout, build_blueprint
    from rigreplay.replay.rerun_out.live_bus import LiveSender
    from rigreplay.replay.rerun_out.sinks import new_stream

    tire, rig = load_tire(S / "tires/tire2.toml"), load_rig(S / "rig.toml")
    tmp = Path(tempfile.mkdtemp(prefix="bench_live."))
    window = Window(load_dbc(S / "rig.dbc"), load_map(None), source=str(tmp / "rec.blf"))
    session = LiveSession(window, tire, rig, LiveOptions(workers=1, show_s=1.3 if args.sink == "rrd" else 0.3,
                                                         receive=args.receive))
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=PORT)
    enlarge_receive_buffer(bus)
    time.sleep(3.0)  # the worker process is up and warm
    est_pids, slow_pids = list(session.pool._processes), list(session.slow_pool._processes)
    worker_pids = est_pids + slow_pids
    latency, samples, kept, stages, tick_start = Latency(), [], [], Stages(), [0.0, 0.0]
    cpu0, ecpu0, scpu0, wall0 = _self_cpu_s(), _workers_cpu_s(est_pids), _workers_cpu_s(slow_pids), time.monotonic()
    next_sample, threads, names = [wall0], [], {}
    stream_ = new_stream("bench_live")
    with _sink(args.sink, tmp, stream_, build_blueprint(Layout([]))) as st:
        sender = LiveSender(st, tire, rig, analysis=session.analysis, signals_every_s=1.0 if args.sink == "rrd" else 0.0)

        def on_tick(t):
            a, ca = time.perf_counter(), time.thread_time()
            sender.tick(t)
            b, cb = time.perf_counter(), time.thread_time()
            st.flush()
            stages.add(a - tick_start[0], b - a, time.perf_counter() - b,
                       cpu=(ca - tick_start[1], cb - ca, time.thread_time() - cb))
            kept.extend(t.finished[:max(0, args.events - len(kept))])
            latency.add(t.bus_t_s, time.time())
            now = time.monotonic()
            if now >= next_sample[0]:
                samples.append((now - wall0, _self_cpu_s() - cpu0, _workers_cpu_s(est_pids) - ecpu0,
                                _workers_cpu_s(slow_pids) - scpu0, _rss_mb(), sum(_rss_mb(p) for p in worker_pids)))
                threads.append((now, _threads_cpu_s()))
                names.update(_thread_names())
                next_sample[0] = now + 10.0

        step = session.step

        def timed_step(msgs, **kw):
            tick_start[:] = time.perf_counter(), time.thread_time()
            return step(msgs, **kw)

        session.step = timed_step
        prof = None
        if args.profile is not None:
            import cProfile

            prof = cProfile.Profile(time.thread_time)
            prof.enable()
        # the player starts once the sink is up (a viewer server takes 2 s): frames sent before the
        # session reads would wait in the socket and count as the session's latency
        proc = subprocess.Popen([sys.executable, __file__, "--player", "--minutes", str(minutes), "--gap-s",
                                 str(args.gap_s)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
        main0, run0 = time.thread_time(), time.monotonic()
        end = run_bus(bus, session, on_tick=on_tick, recorder=Recorder(tmp / "rec.blf"), idle_stop_s=2.0,
                      stop=lambda: proc.poll() is not None and time.monotonic() - wall0 > 5)
        main_cpu, run_s = time.thread_time() - main0, time.monotonic() - run0
        if prof is not None:
            prof.disable()
            prof.dump_stats(args.profile)
        sender.close()
    bus.shutdown()
    played = json.loads(proc.stdout.read().strip().splitlines()[-1])
    report(args, minutes, end, played, latency, samples, session, kept, tire, rig)
    print(f"  per tick (ms, p50 / p99 / max): {stages.text()}")
    print(f"  main thread CPU (% of a core over the run): {100 * main_cpu / run_s:.1f}, of which " + ", ".join(
        f"{name} {100 * c / run_s:.1f}" for name, c in zip(("step", "send", "flush"), stages.cpu, strict=True))
        + f"; the rest (the receive: bus.recv and the BLF writer; the loop) {100 * (main_cpu - stages.cpu.sum()) / run_s:.1f}")
    (w0, a), (w1, b) = threads[0], threads[-1]
    use = sorted(((b[t] - a.get(t, 0.0)) / (w1 - w0), t) for t in b)[::-1]
    print("  session threads (% of a core): " + ", ".join(f"{names.get(t, 'native')} {100 * c:.1f}"
                                                          for c, t in use if c >= 0.002))


def report(args, minutes, end, played, latency, samples, session, kept, tire, rig) -> None:
    wall, cpu, ecpu, scpu, rss, wrss = samples[-1]
    pct = lambda x, w=wall: f"{100 * x / w:.1f} %"  # noqa: E731
    print(f"bench_live: {minutes:g} min at {RATE_HZ:.0f} frames/s (gap {args.gap_s:g} s between tests), "
          f"{played['sent']} sent, {end.frames} received ({played['sent'] - end.frames} lost), "
          f"{len(session.results)} events analyzed, player at most {1e3 * played['late_s']:.1f} ms late")
    for a, b in itertools.pairwise(samples[::6]):
        d = b[0] - a[0]
        print(f"    {a[0]:5.0f}-{b[0]:5.0f} s: session {pct(b[1] - a[1], d):>6}, estimates {pct(b[2] - a[2], d):>6}, "
              f"model+final {pct(b[3] - a[3], d):>6}, RSS {b[4]:.0f} / {b[5]:.0f} MB")
    rows, firsts, helds = [], [], []
    for f in kept:
        i = f.analysis.event.index
        first, held = observable_at(f, tire, rig, session.opt.analysis)
        got = session.first_v_star.get(i)
        if first is None or got is None:
            print(f"  event {i}: v* observable at {first} (held {held}), first reported {got}")
            continue
        d_first = got[0] - (session.window.t0 + first)
        d_held = None if held is None else got[0] - (session.window.t0 + held)
        firsts.append(d_first)
        helds += [] if d_held is None else [d_held]
        print(f"  event {i}: v* with the data to t = {first:.3f} s (first), {held or float('nan'):.3f} s (held); "
              f"reported with data to {got[1]:.3f} s, {1e3 * d_first:.0f} / "
              f"{float('nan') if d_held is None else 1e3 * d_held:.0f} ms after those frames arrived")
    rss_at = [next((s for s in samples if s[0] >= 60.0 * m), None) for m in (1, 5, 10)]
    rss_text = ", ".join(f"{s[4]:.0f} MB at {s[0] / 60:.0f} min" for s in rss_at if s is not None)
    ms = lambda q: f"{latency.percentile_ms(q):.0f}"  # noqa: E731
    rows = [("latency frame -> viewer sink p50 / p99 / p99.9", "p99 <= 100 ms", f"{ms(50)} / {ms(99)} / {ms(99.9)} ms"),
            ("CPU, session process", "< 25 % of a core", pct(cpu)),
            ("CPU, workers (estimates / model+final)", "", f"{pct(ecpu)} / {pct(scpu)}"),
            ("RSS, session", "flat", f"{rss_text}; {rss:.0f} MB at the end"),
            ("RSS, workers", "", f"{samples[0][5]:.0f} -> {wrss:.0f} MB"),
            ("first v* after the data (first / held), worst of the events", "<= 0.5 s",
             f"{1e3 * max(firsts):.0f} / {1e3 * max(helds):.0f} ms" if firsts and helds else "-")]
    print(f"\n| {minutes:g} min, {end.frames} frames | target | measured |\n|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")


if __name__ == "__main__":
    main()
