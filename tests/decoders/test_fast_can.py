"""The compiled BLF/ASC/candump parsers give python-can's frames, bit for bit, or step aside."""
from __future__ import annotations


import can
import numpy as np
import pytest

from rigreplay.decoders.formats import format_of
from rigreplay.decoders.fast_can import read_fast

from ..conftest import EXTERNAL, SAMPLES

CAN_SUFFIXES = (".blf", ".asc", ".log", ".gz")


def logs():
    found = sorted(p for p in SAMPLES.iterdir() if p.suffix in CAN_SUFFIXES)
    ext = EXTERNAL / "python-can"
    if ext.exists():
        found += sorted(p for p in ext.iterdir() if p.suffix in CAN_SUFFIXES)
    return found


def python_can(path):
    return list(can.LogReader(str(path)))


@pytest.mark.parametrize("path", logs(), ids=lambda p: p.name)
def test_fast_parser_equals_python_can_or_declines(path):
    raw = read_fast(path, format_of(path))
    if raw is None:
        pytest.skip("declined: python-can reads this one")
    ref = python_can(path)
    assert raw.t_s.size == len(ref)
    np.testing.assert_array_equal(raw.t_s, [m.timestamp for m in ref])
    assert [raw.channel_names[c] for c in raw.channel_code] == [str(m.channel) for m in ref]
    assert raw.arbitration_id.tolist() == [m.arbitration_id for m in ref]
    assert raw.is_extended_id.tolist() == [m.is_extended_id for m in ref]
    assert raw.is_fd.tolist() == [m.is_fd for m in ref]
    assert raw.is_remote_frame.tolist() == [m.is_remote_frame for m in ref]
    assert raw.is_error_frame.tolist() == [m.is_error_frame for m in ref]
    assert raw.dlc.tolist() == [m.dlc for m in ref]
    assert [bytes(raw.payload[a:b]) for a, b in zip(raw.offsets[:-1], raw.offsets[1:], strict=False)] == [bytes(m.data) for m in ref]


def test_fast_path_covers_the_rig_formats_and_real_blf_objects():
    for name in ("tire2_v10.blf", "tire1_v10.asc", "tire1_v10.log", "tire2_truncated.blf"):
        assert read_fast(SAMPLES / name, format_of(SAMPLES / name)) is not None, name
    ext = EXTERNAL / "python-can"
    if ext.exists():  # CAN FD, FD-64 and error objects written by Vector tools
        for name in ("test_CanFdMessage.blf", "test_CanFdMessage64.blf", "test_CanErrorFrameExt.blf",
                     "test_CanMessage2.blf", "issue_1905.blf", "test_CanMessage.asc.gz"):
            assert read_fast(ext / name, format_of(ext / name)) is not None, name


def test_truncated_blf_reports_why():
    raw = read_fast(SAMPLES / "tire2_truncated.blf", format_of("x.blf"))
    assert raw.incomplete and "header declares" in raw.incomplete


@pytest.mark.parametrize("lengths", [[8] * 50, [0, 1, 8, 3, 64, 12, 0, 8], [5]])
def test_payload_matrix_is_each_frames_bytes_zero_padded(lengths):
    import polars as pl

    from rigreplay.decoders.can_frames import payload_matrix

    rng = np.random.default_rng(len(lengths))
    payloads = [rng.integers(0, 256, n).astype(np.uint8).tobytes() for n in lengths]
    m, length = payload_matrix(pl.DataFrame({"payload": pl.Series(payloads, dtype=pl.Binary)}))
    assert m.shape == (len(lengths), max(lengths)) and length.tolist() == lengths
    for row, p in zip(m, payloads, strict=True):  # a plain Python route
        assert bytes(row[: len(p)]) == p and not row[len(p):].any()


def test_blf_of_64_byte_fd_frames_grows_its_payload_buffer_and_matches_python_can(tmp_path):
    """A BLF of CAN FD frames with 64 data bytes each: more payload than the parser's first
    buffer (8 bytes a frame) holds, so it must grow; the frames equal python-can's."""
    import can

    from rigreplay.decoders.can_frames import _read_with_python_can, read_frames

    path = tmp_path / "fd.blf"
    rng = np.random.default_rng(9)
    with can.BLFWriter(str(path)) as w:
        for i in range(300):
            w.on_message_received(can.Message(timestamp=1_793_700_000 + i * 1e-3, arbitration_id=int(rng.integers(0, 0x7FF)),
                                              is_fd=True, is_extended_id=False, channel=1,
                                              data=rng.integers(0, 256, 64).astype(np.uint8).tobytes()))
    ours, theirs = read_frames(path), _read_with_python_can(path)
    assert ours.height == theirs.height == 300
    for c in ours.columns:
        assert ours[c].to_list() == theirs[c].to_list(), c
