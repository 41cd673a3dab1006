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
field, an asammdf that cannot open the file) goes to python-can's reader. A file the direct
reader reads with damage (a data block cut or corrupt) keeps the frames of its intact blocks and
says where it is damaged (the last batch's ``incomplete``), as every damaged log does.

asammdf (under both other routes) runs in a child process (``decoders/mf4_fallback.py``): it
segfaults on some damaged files, and that is then a ``CorruptLogError`` naming the signal, not the
end of the CLI or of a batch. A file the direct reader reads starts no child, nor does one cut
before its channel layout (``mf4_layout.layout_cut_reason``: no reader can know its channels; tried
on 117 cuts of three logs, asammdf and python-can read none of them).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CorruptLogError
from ..mf4_layout import Declined
from ..notes import note
from .common import RawFrames, _int_channels


def read_mf4(path: Path) -> RawFrames:
    """The file's CAN frames as arrays: the direct block reader, else (in a child process)
    asammdf's arrays, else python-can's reader."""
    from .mf4_blocks import read_direct

    got = read_direct(path)
    if got is not None:
        return got
    why = _layout_cut(path)
    if why is not None:  # no reader can know the groups' channels: no child process to learn that
        raise CorruptLogError(str(path), f"cannot open as .mf4: {why}; nothing could be read")
    return read_with_asammdf(path)


def _layout_cut(path: Path) -> str | None:
    """``mf4_layout.layout_cut_reason`` of the file (mapped, not read)."""
    import mmap

    from ..mf4_layout import layout_cut_reason

    with open(path, "rb") as f:
        if f.seek(0, 2) < 64:
            return None
        raw = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        return layout_cut_reason(raw)
    finally:
        raw.close()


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


# ---------------------------------------------------------------- asammdf's arrays, python-can's reader: in a child


def read_with_asammdf(path: Path) -> RawFrames:
    """The frames of a file the direct reader declines: asammdf's arrays of each group, else
    python-can's reader, both in a child process (``decoders/mf4_fallback.py``: asammdf segfaults
    on some damaged files). A crash of the child is a ``CorruptLogError`` naming the signal;
    python-can's errors and notes are raised and made here as if it had run in this process."""
    got = _in_child(path, "asammdf")
    if got["route"] == "asammdf":
        try:
            return merge_groups(got["parts"])
        except Exception:  # arrays of an unexpected shape (a damaged layout asammdf read): python-can decides
            got = _in_child(path, "python-can")
    for message, module, name in got["notes"]:
        note(message, _class(module, name, Warning) or UserWarning, stacklevel=3)
    if "error" in got:
        module, name, what = got["error"]
        raise (_class(module, name, CorruptLogError) or CorruptLogError)(str(path), what)
    a = got["arrays"]
    return RawFrames(a["t_s"], a["channel_code"], tuple(got["channel_names"]), a["arbitration_id"],
                     a["is_extended_id"], a["is_fd"], a["is_remote_frame"], a["is_error_frame"], a["dlc"],
                     a["payload"], a["offsets"], got.get("incomplete"))


CHILD_CODE = "import sys; from rigreplay.decoders.mf4_fallback import main; main(sys.argv[1:])"
# The child's time limit: a damaged layout can send a reader round a loop. Assumed reading speeds:
# asammdf's arrays ~100 MB/s, python-can's reader (a Message per frame) ~10 MB/s here; the limit
# leaves that last one a margin of 2 on top of a minute for start-up.
CHILD_BASE_S = 60.0
CHILD_S_PER_MB = 0.2


def _in_child(path: Path, start: str) -> dict:
    """What ``mf4_fallback.main`` wrote for the file (its meta, with ``parts`` or ``arrays``)."""
    import json
    import signal
    import subprocess
    import sys
    import tempfile

    limit_s = CHILD_BASE_S + CHILD_S_PER_MB * path.stat().st_size / 1e6
    with tempfile.TemporaryDirectory(prefix="rigreplay-mf4-") as tmp:
        out = Path(tmp) / "frames.npz"
        # -P: not the working directory's modules; stdin closed, stdout and stderr kept for a failure
        try:
            done = subprocess.run([sys.executable, "-P", "-c", CHILD_CODE, str(path), str(out), start],
                                  stdin=subprocess.DEVNULL, capture_output=True, timeout=limit_s)
        except subprocess.TimeoutExpired:  # (run has killed the child)
            raise CorruptLogError(str(path), f"asammdf / python-can did not finish reading it in {limit_s:.0f} s "
                                             "(stopped): the file is damaged; nothing could be read") from None
        if done.returncode < 0:
            sig = -done.returncode
            name = signal.Signals(sig).name if sig in signal.valid_signals() else "unknown"
            raise CorruptLogError(str(path), f"asammdf crashed reading it (signal {sig}, {name}): the file is damaged; "
                                             "nothing could be read")
        if done.returncode or not out.exists():
            last = (done.stderr.decode("utf-8", "replace").strip().splitlines() or ["no message"])[-1]
            raise CorruptLogError(str(path), f"the MF4 reader of asammdf / python-can failed on it ({last})")
        with np.load(out, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in z.files if k != "meta"}
    if meta["route"] == "asammdf":
        parts = [{} for _ in range(meta["groups"])]
        for key, v in arrays.items():
            i, _, k = key.partition(".")
            parts[int(i)][k] = v
        meta["parts"] = parts
    else:
        meta["arrays"] = arrays
    return meta


def _class(module: str, name: str, base: type) -> type | None:
    """The class the child named (a note's category, an error's type) if it is a ``base``."""
    import importlib

    try:
        got = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        return None
    return got if isinstance(got, type) and issubclass(got, base) else None
