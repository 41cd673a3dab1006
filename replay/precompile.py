"""Compile every numba kernel once, ahead of the first real run (``make setup`` runs this).

It runs the whole pipeline on a tiny simulated test: the rig simulator writes a short log in
format with a compiled reader (BLF, ASC, candump, MCAP with JSON, protobuf and ROS 2 CAN frames), each is decoded and
analyzed (events, the model alongside, the v* estimator), a small bifurcation sweep and a
friction fit run; numba caches what they compile (``cache=True``) beside the modules, so later
processes load it instead of compiling. Prints what it did and how long it took.

    python -m rigreplay.replay.precompile [--samples DIR]

``--samples`` names the folder with the tire and rig files (default: the repository's
sample_logs/ beside the package; ``make wheel`` names it for the package it installs).
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
import warnings
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    """Compiles and caches the kernels by running the pipeline on short simulated logs; the exit status."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m rigreplay.replay.precompile", description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=Path, default=Path(__file__).resolve().parents[1] / "sample_logs",
                    help="the folder holding tires/tire2.toml and rig.toml (default: the repository's sample_logs/)")
    args = ap.parse_args(argv)
    os.environ.setdefault("RIGREPLAY_QUIET_COMPILE", "1")  # this is the compile step: no notice
    from .startup import prepare

    prepare()  # as the CLI's processes: the same kernels (for numba's generic CPU) compiled and cached
    t0 = time.perf_counter()
    print("rigreplay: compiling the numerical kernels (once per install) ...", flush=True)
    import numpy as np

    from .logs import open_log
    from ..models import load_rig, load_tire, sweep
    from ..models.identify import DrumEvent, fit_friction
    from .analysis.analyze import analyze
    from .cli import main as cli

    root = args.samples
    tire_f, rig_f = root / "tires" / "tire2.toml", root / "rig.toml"
    if not tire_f.exists():  # an installed package without the repository's sample logs
        print("  (no sample_logs/ beside the package: compiling on first use instead)")
        return 0
    tire, rig = load_tire(tire_f), load_rig(rig_f)
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for suffix, extra in ((".blf", []), (".asc", []), (".log", []), (".mcap", []),
                              ("_can.mcap", ["--mcap-encoding", "can"]),  # ROS 2 CAN frames: their CDR parser
                              ("_pb.mcap", ["--mcap-encoding", "protobuf"])):  # flat protobuf: the wire parser
            log = Path(tmp) / f"warm{suffix}"
            rc = cli(["simulate", "--tire", str(tire_f), "--rig", str(rig_f), "-o", str(log), "--v0-mps", "6", *extra])
            if rc != 0:
                return rc
            rec = open_log(log).recording()
            a = analyze(rec, tire, rig)
        ev = a.events[0].event
        f = rec.frame
        sl = slice(ev.i_lock, ev.i_end)
        t, v, fz = f["t_s"].to_numpy()[sl], f["dyno_speed_mps"].to_numpy()[sl], f["normal_load_n"].to_numpy()[sl]
        fit_friction([DrumEvent(t, v, fz, f["ring_speed_radps"].to_numpy()[sl])], tire, rig)
        fit_friction([DrumEvent(t, v, fz, None)], tire, rig)  # a log without a ring channel: the drum's RK4
        sweep(tire, rig, {"kt_nm_per_rad": np.geomspace(4000, 40000, 4), "kst_nm_per_rad": np.geomspace(2000, 60000, 3)})
        import polars as pl

        from ..decoders.can_frames import payload_matrix

        payload_matrix(pl.DataFrame({"payload": pl.Series([b"\x01", b"\x01\x02"], dtype=pl.Binary)}))  # mixed DLCs
        from .analysis.sensor import SensorResponse

        SensorResponse(1e-3, 1e-3).apply(np.linspace(0.0, 0.01, 11), np.ones(11))  # its low-pass, whatever the fits found
    print(f"rigreplay: kernels compiled and cached in {time.perf_counter() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
