"""The readers of an MF4 file the direct block reader (``fast_can/mf4_blocks.py``) declines —
asammdf's arrays of each bus-logging group, else python-can's MF4Reader (asammdf under it too) —
run in a child process: asammdf segfaults on some damaged files, and a crash in the reading
process would take the CLI, or a whole batch, with it. ``fast_can/mf4.py`` starts the child
(``python -P -c``: a fresh interpreter, not a fork of a large parent) and reads back what it wrote.

This module is what the child imports: numpy and asammdf for the arrays (not numba, polars or
python-can: the child starts in a fraction of a second more than asammdf's own import), the
python-can route (``can_frames``) only when asammdf's arrays decline the file. The child writes
one ``.npz``: each group's arrays (``parts``, merged by the parent as python-can merges them), or
python-can's frames as ``RawFrames`` columns, or the error python-can's route raised; with the
notes it made (re-issued by the parent) in a JSON ``meta`` entry.
"""
from __future__ import annotations

import json
import sys

import numpy as np

from .mf4_layout import KINDS

RAW_FIELDS = ("t_s", "channel_code", "arbitration_id", "is_extended_id", "is_fd", "is_remote_frame",
              "is_error_frame", "dlc", "payload", "offsets")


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


def _open(path: str):
    """asammdf's MDF of the file, or None (asammdf missing, or it cannot open the file)."""
    try:
        from asammdf import MDF
    except ImportError:
        return None
    import gc

    mdf = None
    hook, sys.unraisablehook = sys.unraisablehook, (lambda _: None)
    try:
        # (process_bus_logging: asammdf would scan every frame's id at open, for its own bus views)
        mdf = MDF(path, process_bus_logging=False)
    except Exception as exc:  # asammdf raises many kinds on a file it cannot open: python-can's path reports it
        exc.__traceback__ = None  # its frames hold the half-built MDF: let it go now, while muted
    if mdf is None:
        gc.collect()  # a half-built MDF complains from its __del__: not for the user
    sys.unraisablehook = hook
    return mdf


def asammdf_parts(path: str) -> list[dict] | None:
    """The frames of each CAN bus-event group with records, through asammdf's arrays (one dict of
    columns a group, ``merge_groups``'s input), or None: python-can's reader must take the file."""
    mdf = _open(path)
    if mdf is None:
        return None
    from asammdf.blocks.v4_constants import BUS_TYPE_CAN, FLAG_CG_BUS_EVENT, SOURCE_BUS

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
    return parts or None


def _python_can(path: str, arrays: dict, meta: dict) -> None:
    """python-can's frames of the file (``can_frames``' route: its errors, its notes) into ``arrays``."""
    from pathlib import Path

    from .can_frames import _read_with_python_can, raw_from_frame
    from .errors import DecodeError
    from .notes import collecting

    with collecting() as notes:
        try:
            raw = raw_from_frame(_read_with_python_can(Path(path)))
        except DecodeError as exc:
            meta["error"] = [type(exc).__module__, type(exc).__qualname__, exc.what]
            raw = None
    meta["notes"] = [[m, c.__module__, c.__qualname__] for m, c in notes]
    if raw is not None:
        arrays.update({f: getattr(raw, f) for f in RAW_FIELDS})
        meta["channel_names"] = list(raw.channel_names)
        meta["incomplete"] = raw.incomplete


def main(argv: list[str]) -> None:
    """The child: ``argv`` is [MF4 path, output .npz path, "asammdf" | "python-can" (the route to start at)]."""
    path, out, start = argv
    arrays: dict = {}
    meta: dict = {"route": "asammdf"}
    parts = asammdf_parts(path) if start == "asammdf" else None
    if parts is not None:
        meta["groups"] = len(parts)
        arrays = {f"{i}.{k}": v for i, p in enumerate(parts) for k, v in p.items()}
    else:
        meta["route"] = "python-can"
        _python_can(path, arrays, meta)
    np.savez(out, meta=np.array(json.dumps(meta)), **arrays)
