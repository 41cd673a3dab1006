"""ROS 2 can_msgs/Frame in MCAP parsed as arrays: the frames mcap-ros2's deserialiser gives."""
from __future__ import annotations


import numpy as np
import pytest

import rigreplay.decoders.mcap_log as mcap_log
from rigreplay.decoders.mcap_can import can_frame_table
from rigreplay.replay.simulator.mcap_log import CAN_FRAME_MSGDEF

from ..conftest import SAMPLES


def _one_by_one(path, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(mcap_log, "_can_arrays", lambda item, out: False)  # mcap-ros2's decoder, message by message
        return mcap_log.read_mcap(path, with_can=True).can_frames


@pytest.fixture
def mixed_can_mcap(tmp_path):
    """Two topics, three frame ids (one empty), remote, extended and error frames, DLC 0..8."""
    from mcap_ros2.writer import Writer

    rng = np.random.default_rng(7)
    path = tmp_path / "mixed_can.mcap"
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096)
        schema = w.register_msgdef("can_msgs/msg/Frame", CAN_FRAME_MSGDEF)
        for i in range(3000):
            ns = 1_700_000_000_000_000_000 + i * 1_000_003
            dlc = int(rng.integers(0, 9))
            w.write_message(topic=("/can/a", "/can/b")[i % 2], schema=schema, log_time=ns, publish_time=ns, message={
                "header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                           "frame_id": ("can0", "vehicle_can_long_name", "")[i % 3]},
                "id": int(rng.integers(0, 1 << 29)), "is_rtr": bool(i % 11 == 0), "is_extended": bool(i % 3 == 0),
                "is_error": bool(i % 17 == 0), "dlc": dlc,
                "data": rng.integers(0, 256, 8).tolist()})
        w.finish()
    return path


@pytest.mark.parametrize("name", ["sample", "mixed"])
def test_can_frames_as_arrays_equal_mcap_ros2s(name, mixed_can_mcap, monkeypatch):
    path = SAMPLES / "tire2_v10_rawcan.mcap" if name == "sample" else mixed_can_mcap
    ours = mcap_log.read_mcap(path, with_can=True).can_frames
    ref = _one_by_one(path, monkeypatch)
    assert ours.height == ref.height > 1000
    assert ours.equals(ref)
    if name == "mixed":
        assert set(ours["channel"].to_list()) == {"can0", "vehicle_can_long_name", None}
        assert ours["is_remote_frame"].any() and ours["is_error_frame"].any() and ours["is_extended_id"].any()


def test_a_message_off_the_layout_is_declined():
    good = bytes([0, 1, 0, 0]) + (5).to_bytes(4, "little") + (0).to_bytes(4, "little") + (5).to_bytes(4, "little") \
        + b"can0\0" + b"\0\0\0" + (0x123).to_bytes(4, "little") + bytes([0, 0, 0, 2]) + bytes(range(8))
    start, end, t = np.array([0]), np.array([len(good)]), np.array([10**9])
    raw = can_frame_table(good, start, end, t)
    assert raw is not None and raw.arbitration_id.tolist() == [0x123] and raw.channel_names == ("can0",)
    assert bytes(raw.payload[raw.offsets[0]:raw.offsets[1]]) == bytes([0, 1])
    big_endian = bytes([0, 0]) + good[2:]
    assert can_frame_table(big_endian, start, end, t) is None
    assert can_frame_table(good[:-3], start, end - 3, t) is None  # cut short
