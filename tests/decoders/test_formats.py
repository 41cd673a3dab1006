"""The one registry of log formats (decoders/formats.py) against python-can's own registries."""
from __future__ import annotations

import pytest
from can.io.logger import MESSAGE_WRITERS
from can.io.player import MESSAGE_READERS

from rigreplay.decoders.errors import UnsupportedFormatError
from rigreplay.decoders.formats import MCAP_ENCODINGS, format_of, is_log, manifest_path

from ..conftest import ROOT, SAMPLES


@pytest.mark.parametrize("suffix", sorted(MESSAGE_READERS))
def test_every_suffix_python_can_reads_is_a_can_log(suffix):
    f = format_of(f"x{suffix}")
    assert f.family == "can" and f.metadata_in_sidecar and f.base == suffix


def test_gz_mcap_and_unknown_suffixes():
    assert format_of("run.ASC.gz").base == ".asc" and format_of("run.asc.gz").suffix == ".asc.gz"
    m = format_of("run.mcap")
    assert m.family == "mcap" and not m.metadata_in_sidecar
    with pytest.raises(UnsupportedFormatError, match=r"no reader for \.xlsx \(known: .*\.blf.*\.mcap"):
        format_of("t.xlsx")
    assert not is_log("notes.md") and is_log(SAMPLES / "tire2_v10.blf")
    assert manifest_path(SAMPLES / "tire2_v10.blf").exists()


def test_writing_offers_what_python_can_writes_and_reads_back():
    assert format_of("a.blf", writing=True).family == "can"
    assert ".txt" in MESSAGE_WRITERS
    with pytest.raises(UnsupportedFormatError, match="no writer for .txt"):
        format_of("a.txt", writing=True)


def test_the_simulator_writes_every_mcap_encoding_the_readers_know():
    from rigreplay.replay.simulator.recording import WRITERS

    assert {enc for fam, enc in WRITERS if fam == "mcap"} == set(MCAP_ENCODINGS)


def test_the_sample_logs_dbc_is_the_simulators():
    """rig.dbc is written beside every simulated CAN log from the package's copy: the two are one."""
    assert (SAMPLES / "rig.dbc").read_text() == (ROOT / "replay/simulator/rig.dbc").read_text()
