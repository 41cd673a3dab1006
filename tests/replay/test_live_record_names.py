"""What a user finds while `live --record` runs, and what a virtual bus does not do."""
from __future__ import annotations

import can

from rigreplay.decoders.formats import is_log
from rigreplay.replay.cli import main
from rigreplay.replay.live.recorder import Recorder

from ..conftest import SAMPLES


def test_the_recording_is_visible_beside_its_final_name_and_no_batch_reads_it(tmp_path):
    out = tmp_path / "run.blf"
    rec = Recorder(out)
    rec.listener.on_message_received(can.Message(timestamp=1.7e9, arbitration_id=0x101, data=bytes(8),
                                                 is_extended_id=False))
    assert rec.part == tmp_path / "run.blf.part" and rec.part.exists() and not out.exists()
    assert not is_log(rec.part)  # a batch over the folder skips it
    rec.close()
    assert out.exists() and not rec.part.exists() and len(list(can.BLFReader(str(out)))) == 1


def test_analyze_of_a_log_still_being_recorded_says_where_it_is(tmp_path, capsys):
    (tmp_path / "run.blf.part").write_bytes(b"")
    assert main(["analyze", str(tmp_path / "run.blf")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"error: {tmp_path / 'run.blf'}: No such file") and "run.blf.part beside it" in err


def test_play_on_a_virtual_bus_says_no_other_process_hears_it(capsys):
    assert main(["play", str(SAMPLES / "tire1_v10.asc"), "--interface", "virtual", "--channel", "rr-test",
                 "--pace", "1000"]) == 0
    cap = capsys.readouterr()
    assert "only between buses of one process" in cap.err and "udp_multicast" in cap.err
    assert "no other process heard them" in cap.out
