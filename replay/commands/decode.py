"""``rigreplay decode``: a rig log as a table (Parquet or CSV)."""
from __future__ import annotations

import argparse
from pathlib import Path

from . import _types as T

HELP = "decode a rig log (CAN or MCAP) into a Parquet or CSV table"
DESCRIPTION = """\
Decode a rig log into one table. By default the aligned recording: t_s (seconds from the
first sample) and one column per role of the channel map, in SI units (dyno_speed_mps,
wheel_speed_radps, ring_speed_radps, normal_load_n, brake_torque_nm, brake_pressure_pa,
ring_twist_rad, test_phase), on the ring-speed samples; NaN across gaps in a channel.
--table frames writes the raw CAN frames instead (t_s, channel, id, flags, dlc, payload).

CAN logs: .blf .asc .log (candump) .trc .csv .mf4 .db and .gz of the text ones, decoded
with --dbc (default: the DBC named in <log>.manifest.json, or the one .dbc beside the log).
MCAP: JSON, protobuf and ROS 2 messages; raw CAN frames in MCAP are decoded with the DBC.
--channels maps your rig's signals/topics to the roles (default: the sample rig's map,
rigreplay/decoders/default_channels.toml, which documents the format).

examples:
  rigreplay decode sample_logs/tire2_v10.blf -o out/tire2.parquet
  rigreplay decode sample_logs/tire1_v10.asc --dbc sample_logs/rig.dbc -o out/tire1.csv
  rigreplay decode my_rig.mcap --channels my_rig_channels.toml -o out/my_rig.parquet
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=T.log_path, metavar="LOG",
                   help="rig log: CAN (any python-can format) or .mcap; a path or a URL fsspec reads")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT", help="table to write: .parquet or .csv")
    p.add_argument("--dbc", type=Path, metavar="DBC", help="CAN database for CAN logs / raw CAN in MCAP")
    p.add_argument("--channels", type=Path, metavar="MAP.toml", help="channel mapping (roles -> signals/topics)")
    p.add_argument("--table", choices=("recording", "frames"), default="recording",
                   help="recording: aligned SI roles (default); frames: raw CAN frames")


def _write_parquet(frame, path: Path) -> None:
    frame.write_parquet(path)


def _write_csv(frame, path: Path) -> None:
    import polars as pl

    if "payload" in frame.columns:  # CSV has no bytes: hex, as candump writes them
        frame = frame.with_columns(pl.col("payload").bin.encode("hex"))
    frame.write_csv(path)


WRITERS = {".parquet": _write_parquet, ".csv": _write_csv}


def run(args: argparse.Namespace) -> int:
    from ...decoders.recording import open_recording, raw_frames
    from ..atomic import atomic_path
    from ..errors import OutputError, ReplayError

    writer = WRITERS.get(args.output.suffix.lower())
    if writer is None:
        raise OutputError(str(args.output), f"cannot write {args.output.suffix or 'files without a suffix'} "
                                            f"(known: {', '.join(WRITERS)})")
    if args.table == "frames":
        frame = raw_frames(args.log)
        if frame is None:
            raise ReplayError(str(args.log), "has no raw CAN frames (use --table recording)")
        what = "CAN frames"
    else:
        rec = open_recording(args.log, dbc=args.dbc, channels=args.channels)
        frame = rec.frame
        what = f"samples x {frame.width - 1} columns ({rec.duration_s:.2f} s)"
    with atomic_path(args.output) as tmp:
        writer(frame, tmp)
    print(f"wrote {args.output}: {frame.height} {what}")
    return 0
