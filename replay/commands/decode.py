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
    """``decode``: the log, the table to write (.parquet or .csv), the DBC, the channel map and
    ``--table`` (the aligned recording or the raw frames)."""
    p.add_argument("log", type=T.log_path, metavar="LOG",
                   help="rig log: CAN (any python-can format) or .mcap; a path or a URL fsspec reads")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT", help="table to write: .parquet or .csv")
    p.add_argument("--dbc", type=Path, metavar="DBC", help="CAN database for CAN logs / raw CAN in MCAP")
    p.add_argument("--channels", type=Path, metavar="MAP.toml", help="channel mapping (roles -> signals/topics)")
    p.add_argument("--table", choices=("recording", "frames"), default="recording",
                   help="recording: aligned SI roles (default); frames: raw CAN frames")


def _frame_slices(log):
    """(what, schema, slices): the raw CAN frames of a log (``logs.Log``) a batch at a time."""
    from ...decoders.can_frames import FRAME_SCHEMA, frames_table
    from ...decoders.errors import DecodeError
    from ..errors import ReplayError

    try:
        batches = log.frame_batches()
    except DecodeError as exc:
        raise ReplayError(str(log.path), f"{exc.what}: use --table recording") from None
    return "CAN frames", FRAME_SCHEMA, (frames_table(b) for b in batches)


def _inputs(args: argparse.Namespace) -> list[Path]:
    """The files decoding reads: the log, its manifest, the DBC and channel map (given or the
    manifest's, or the one .dbc beside the log)."""
    from ...decoders.formats import manifest_path

    log = Path(args.log)
    found = [log, manifest_path(log), args.dbc, args.channels, *sorted(log.parent.glob("*.dbc"))]
    return [p for p in found if p is not None]


def run(args: argparse.Namespace) -> int:
    """``decode``: writes the log's table (the aligned roles or the raw frames) a slice at a time;
    exit status 0."""
    import gc

    # Python's cycle collector off while decoding: a decode makes no cycles worth collecting, and
    # each collection walks every object numba's and polars' imports made (about 90 ms of a 1 M-frame
    # decode: bench/bench_decode.py --only e2e); on again after, for whatever the process does next
    gc.disable()
    try:
        return _run(args)
    finally:
        gc.enable()


def _run(args: argparse.Namespace) -> int:
    from ..atomic import atomic_path, refuse_inputs
    from ..logs import LogOptions, open_log
    from ..table_sink import sink_for, write_slices

    sink_for(args.output)  # an output no sink writes fails before the log is read
    refuse_inputs(args.output, _inputs(args))  # never written over what is read
    log = open_log(args.log, LogOptions(dbc=args.dbc, channels=args.channels))
    if args.table == "frames":
        what, schema, slices = _frame_slices(log)
    else:
        table = log.aligned_slices()
        what = f"samples x {table.n_columns} columns ({table.duration_s:.2f} s)"
        schema, slices = table.schema, table.slices
    with atomic_path(args.output) as tmp:  # decoded and written a slice at a time: memory stays bounded
        rows = write_slices(tmp, slices, schema, name=args.output)
    print(f"wrote {args.output}: {rows} {what}")
    return 0
