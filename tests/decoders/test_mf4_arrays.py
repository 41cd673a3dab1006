"""MF4 bus logging read as arrays (decoders/fast_can/mf4.py) gives the frames python-can's
MF4Reader gives, frame for frame: data, remote and error frames, standard and extended ids,
CAN FD, two bus channels, written by python-can's own MF4Writer."""
from __future__ import annotations


import numpy as np
import pytest

can = pytest.importorskip("can")
pytest.importorskip("asammdf")

from rigreplay.decoders.can_frames import _read_with_python_can, read_frames  # noqa: E402
from rigreplay.decoders.fast_can.mf4 import read_mf4  # noqa: E402


def _write(path, messages):
    with can.MF4Writer(str(path)) as w:
        for m in messages:
            w.on_message_received(m)


def _mixed(n=400, seed=0):
    rng = np.random.default_rng(seed)
    t0 = 1_793_700_000.0
    out = []
    for i in range(n):
        kind = rng.choice(["data", "ext", "fd", "remote", "error"], p=[0.5, 0.2, 0.1, 0.1, 0.1])
        t = t0 + i * 1e-3 + float(rng.uniform(0, 1e-4))
        ch = int(rng.integers(1, 3))
        if kind == "remote":
            out.append(can.Message(timestamp=t, arbitration_id=int(rng.integers(0, 0x7FF)), is_remote_frame=True,
                                   dlc=int(rng.integers(0, 9)), is_extended_id=False, channel=ch))
        elif kind == "error":
            out.append(can.Message(timestamp=t, is_error_frame=True, channel=ch))
        elif kind == "fd":
            size = int(rng.choice([12, 16, 24, 32, 48, 64]))
            out.append(can.Message(timestamp=t, arbitration_id=int(rng.integers(0, 0x1FFFFFFF)), is_extended_id=True,
                                   is_fd=True, data=rng.integers(0, 256, size).astype(np.uint8).tobytes(), channel=ch))
        else:
            ext = kind == "ext"
            out.append(can.Message(timestamp=t, arbitration_id=int(rng.integers(0, 0x1FFFFFFF if ext else 0x7FF)),
                                   is_extended_id=ext, data=rng.integers(0, 256, int(rng.integers(0, 9))).astype(
                                       np.uint8).tobytes(), channel=ch))
    return out


def test_arrays_equal_python_cans_reader_frame_for_frame(tmp_path):
    path = tmp_path / "mixed.mf4"
    _write(path, _mixed())
    assert read_mf4(path) is not None  # the array path took it
    ours, theirs = read_frames(path), _read_with_python_can(path)
    assert ours.height == theirs.height == 400
    for c in ours.columns:
        assert ours[c].to_list() == theirs[c].to_list(), c
    assert ours["is_remote_frame"].sum() > 10 and ours["is_error_frame"].sum() > 10 and ours["is_fd"].sum() > 10


@pytest.mark.slow
def test_a_file_asammdf_cannot_open_goes_to_python_can(tmp_path):
    """python-can's reader takes it (in the child process, as asammdf: tests/decoders/test_mf4_fallback_isolated.py)
    and its error is raised here."""
    from rigreplay.decoders.errors import CorruptLogError

    bad = tmp_path / "x.mf4"
    bad.write_bytes(b"MDF     4.10    " + bytes(100))
    with pytest.raises(CorruptLogError, match="cannot open as .mf4: the header block at byte 64 is cut"):
        read_frames(bad)
