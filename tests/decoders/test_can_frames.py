"""Frames from every python-can test log equal python-can's own reader; broken logs keep what was read."""
from __future__ import annotations

import warnings

import can
import numpy as np
import pytest

from rigreplay.decoders.can_frames import TruncatedLogWarning, payload_matrix, read_frames
from rigreplay.decoders.errors import CorruptLogError, UnsupportedFormatError

from ..conftest import EXTERNAL, SAMPLES


def external_logs():
    folder = EXTERNAL / "python-can"
    return sorted(p for p in folder.iterdir() if p.name != "LICENSE.txt") if folder.exists() else []


@pytest.mark.parametrize("path", external_logs(), ids=lambda p: p.name)
def test_frames_equal_python_can_reader(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = list(can.LogReader(str(path)))
        frames = read_frames(path)
    assert frames.height == len(ref)
    assert frames["arbitration_id"].to_list() == [m.arbitration_id for m in ref]
    assert frames["is_extended_id"].to_list() == [m.is_extended_id for m in ref]
    assert frames["is_fd"].to_list() == [m.is_fd for m in ref]
    assert frames["is_remote_frame"].to_list() == [m.is_remote_frame for m in ref]
    assert frames["is_error_frame"].to_list() == [m.is_error_frame for m in ref]
    assert frames["dlc"].to_list() == [m.dlc for m in ref]
    assert frames["payload"].to_list() == [bytes(m.data) for m in ref]
    np.testing.assert_array_equal(frames["t_s"].to_numpy(), [m.timestamp for m in ref])


def test_payload_matrix_pads_and_keeps_lengths():
    frames = read_frames(SAMPLES / "tire1_v10.log")
    mat, length = payload_matrix(frames)
    assert mat.shape == (frames.height, 8) and np.all(length == 8)
    assert bytes(mat[5]) == frames["payload"][5]


def test_truncated_blf_keeps_frames_and_says_where_it_stopped():
    full = read_frames(SAMPLES / "tire2_v10.blf")
    with pytest.warns(TruncatedLogWarning, match=r"the log breaks off at t = [\d.]+ s into the log \(2026-.*keeping the \d+ frames read"):
        cut = read_frames(SAMPLES / "tire2_truncated.blf")
    assert 0.3 * full.height < cut.height < full.height


@pytest.mark.parametrize("content, suffix", [(b"", ".blf"), (b"this is not a blf file" * 10, ".blf")])
def test_empty_or_wrong_format_is_a_clear_error(tmp_path, content, suffix):
    f = tmp_path / f"bad{suffix}"
    f.write_bytes(content)
    with pytest.raises(CorruptLogError) as info:
        read_frames(f)
    assert str(f) in str(info.value)


def test_unknown_suffix_lists_the_known_ones(tmp_path):
    f = tmp_path / "x.xyz"
    f.write_bytes(b"1")
    with pytest.raises(UnsupportedFormatError, match=r"known: .*\.blf"):
        read_frames(f)


@pytest.mark.parametrize("suffix", [".csv", ".db", ".mf4", ".trc", ".log.gz", ".asc.gz", ".blf", ".asc", ".log"])
def test_every_python_can_format_reads_like_python_can(tmp_path, suffix):
    """Written by python-can's own writer, read back by python-can's reader and by ours."""
    src = list(can.LogReader(str(SAMPLES / "tire1_v10.log")))[:500]
    path = tmp_path / f"x{suffix}"
    with can.Logger(str(path)) as log:
        for m in src:
            log.on_message_received(m)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = list(can.LogReader(str(path)))
        frames = read_frames(path)
    assert frames.height == len(ref) > 400
    assert frames["arbitration_id"].to_list() == [m.arbitration_id for m in ref]
    assert frames["payload"].to_list() == [bytes(m.data) for m in ref]
    np.testing.assert_array_equal(frames["t_s"].to_numpy(), [m.timestamp for m in ref])
