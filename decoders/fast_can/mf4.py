"""MF4 (ASAM MDF 4) bus logging read as arrays: the CAN_DataFrame / CAN_ErrorFrame /
CAN_RemoteFrame channel groups read straight from the file's blocks (``decoders/mf4_layout.py``
the layout, ``mf4_blocks.py`` the records; no asammdf, no pandas, no python-can), or, for a file
that reader declines, taken from asammdf as numpy arrays (one read per group); either instead of
python-can's MF4Reader building one Message per frame. The format's record
(``formats.CAN_FORMATS[".mf4"]``) names ``mf4_blocks.mf4_batches`` (a log of one bus-logging
group handed out a few data blocks at a time, in bounded memory, the next blocks inflating in
threads while the previous batch is decoded) and ``read_mf4`` here (the whole file).

The same frames as python-can's reader (its semantics, copied from python-can 4.6
``can/io/mf4.py``): every bus-event channel group of a CAN source with records; timestamp =
the header's start time + the group's time; identifier & 0x1FFFFFFF; payload the first
DataLength bytes of DataBytes (its length is the DLC, as python-can's Message gives it); a
remote frame's DLC from its DLC channel; no BusChannel, no channel; groups merged in time order
as its ``heapq.merge`` does, ties in group order. Anything else (no bus-logging group, a missing
field, an asammdf that cannot open the file) returns None: python-can's reader then takes the
file. A file the direct reader reads with damage (a data block cut or corrupt) keeps the frames
of its intact blocks and says where it is damaged (the last batch's ``incomplete``), as every
damaged log does.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..mf4_layout import KINDS, Declined
from .common import RawFrames, _int_channels


def read_mf4(path: Path) -> RawFrames | None:
    """The file's CAN frames as arrays (the direct block reader, else asammdf's arrays), or None
    when python-can's reader must take it."""
    from .mf4_blocks import read_direct

    got = read_direct(path)
    return got if got is not None else read_with_asammdf(path)


def merge_groups(parts: list[dict]) -> RawFrames:
    """The groups' frames as one ``RawFrames`` in python-can's order: its ``heapq.merge`` of the
    groups by timestamp, ties in group order. The merge only compares the groups' next frames, so a
    frame earlier than one before it in its own group follows that one: the order is a stable sort
    by each group's running maximum of time."""
    if len(parts) == 1:  # one group (the usual data-frames-only log): already in its order
        cat, data = parts[0], parts[0]["data"]
        order = slice(None)
    else:
        cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != "data"}
        if np.isnan(cat["t_s"]).any():
            raise Declined("a NaN timestamp in a log of several groups")
        key = np.concatenate([np.maximum.accumulate(p["t_s"]) if p["t_s"].size else p["t_s"] for p in parts])
        order = np.argsort(key, kind="stable")
        width = max(p["data"].shape[1] for p in parts)
        data = np.concatenate([np.pad(p["data"], ((0, 0), (0, width - p["data"].shape[1]))) for p in parts])[order]
    length = cat["length"][order]
    longest = int(length.max()) if length.size else 0
    if length.size and int(length.min()) == longest:  # every frame the same length (8 on classic CAN)
        payload = data[:, :longest].reshape(-1)
    else:  # the mask only as wide as the longest frame (not the 64-byte record)
        payload = data[:, :longest][np.arange(longest)[None, :] < length[:, None]]
    offsets = np.concatenate([[0], np.cumsum(length)]).astype(np.int64)
    codes, names = _channels(cat["channel"][order])
    return RawFrames(cat["t_s"][order], codes, names, cat["arbitration_id"][order], cat["is_extended_id"][order],
                     cat["is_fd"][order], cat["is_remote_frame"][order], cat["is_error_frame"][order],
                     cat["dlc"][order], np.ascontiguousarray(payload, np.uint8), offsets)


def _channels(ch: np.ndarray):
    """(code per frame, names): -1 is a group without a BusChannel (python-can's channel None)."""
    if not ch.size or int(ch.min()) >= 0:
        return _int_channels(ch)
    codes, names = _int_channels(ch + 1)
    return codes, tuple(None if n == "0" else str(int(n) - 1) for n in names)


# ---------------------------------------------------------------- asammdf's arrays (a file the direct reader declines)


def _field(sig, name: str, default=None):
    names = sig.samples.dtype.names or ()
    return np.asarray(sig.samples[name]) if name in names else default


def _group_frames(mdf, index: int, kind: str, start: float) -> dict | None:
    sig = mdf.get(kind, index, raw=False)
    n = len(sig.timestamps)
    if not (sig.samples.dtype.names or ()):
        return None
    ident = _field(sig, f"{kind}.ID")
    if ident is None and kind != "CAN_ErrorFrame":
        return None
    zeros = np.zeros(n, bool)
    out = {"t_s": np.asarray(sig.timestamps, np.float64) + start,
           "arbitration_id": (ident.astype(np.uint64) & 0x1FFFFFFF).astype(np.uint32) if ident is not None
           else np.zeros(n, np.uint32),
           "channel": _field(sig, f"{kind}.BusChannel", np.full(n, -1)).astype(np.int64),
           "is_extended_id": _field(sig, f"{kind}.IDE", ~zeros).astype(bool),  # Message's default: extended
           "is_fd": _field(sig, f"{kind}.EDL", zeros).astype(bool),
           "is_remote_frame": np.full(n, kind == "CAN_RemoteFrame") | (_field(sig, f"{kind}.RTR", zeros).astype(bool)
                                                                        if kind == "CAN_ErrorFrame" else zeros),
           "is_error_frame": np.full(n, kind == "CAN_ErrorFrame")}
    length = _field(sig, f"{kind}.DataLength")
    data = _field(sig, f"{kind}.DataBytes")
    if kind == "CAN_RemoteFrame":
        out["dlc"] = _field(sig, f"{kind}.DLC", np.zeros(n)).astype(np.uint8)
        out["length"] = np.zeros(n, np.int64)
        out["data"] = np.zeros((n, 0), np.uint8)
    elif length is not None and data is not None:
        data = np.asarray(data, np.uint8).reshape(n, -1)
        out["length"] = np.minimum(length.astype(np.int64), data.shape[1])
        out["dlc"] = out["length"].astype(np.uint8)
        out["data"] = data
    elif kind == "CAN_ErrorFrame":
        out["length"] = np.zeros(n, np.int64)
        out["dlc"] = np.zeros(n, np.uint8)
        out["data"] = np.zeros((n, 0), np.uint8)
    else:
        return None
    return out


def read_with_asammdf(path: Path) -> RawFrames | None:
    """The frames through asammdf's arrays of each group (the route of a file the direct reader declines)."""
    try:
        from asammdf import MDF
        from asammdf.blocks.v4_constants import BUS_TYPE_CAN, FLAG_CG_BUS_EVENT, SOURCE_BUS
    except ImportError:
        return None
    import gc
    import sys

    mdf = None
    hook, sys.unraisablehook = sys.unraisablehook, (lambda _: None)
    try:
        # (process_bus_logging: asammdf would scan every frame's id at open, for its own bus views)
        mdf = MDF(str(path), process_bus_logging=False)
    except Exception as exc:  # asammdf raises many kinds on a file it cannot open: python-can's path reports it
        exc.__traceback__ = None  # its frames hold the half-built MDF: let it go now, while muted
    if mdf is None:
        gc.collect()  # a half-built MDF complains from its __del__: not for the user
        sys.unraisablehook = hook
        return None
    sys.unraisablehook = hook
    try:
        start = mdf.header.start_time.timestamp()
        parts = []
        for index, group in enumerate(mdf.groups):
            cg = group.channel_group
            src = cg.acq_source
            if not cg.flags & FLAG_CG_BUS_EVENT or cg.cycles_nr == 0 or src is None:
                continue
            if not (src.source_type & SOURCE_BUS) or src.bus_type != BUS_TYPE_CAN:
                continue
            names = [c.name for c in group.channels]
            kind = next((k for k in KINDS if k in names), None)
            if kind is None:
                continue
            got = _group_frames(mdf, index, kind, start)
            if got is None:
                return None
            parts.append(got)
    except Exception:  # an unexpected layout: python-can's reader decides
        return None
    finally:
        mdf.close()
    if not parts:
        return None
    try:
        return merge_groups(parts)
    except Exception:  # arrays of an unexpected shape (a damaged layout asammdf read): python-can decides
        return None
