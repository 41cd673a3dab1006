"""The one registry of log formats (decoders/formats.py) against python-can's own registries."""
from __future__ import annotations

from pathlib import Path

import pytest
from can.io.logger import MESSAGE_WRITERS
from can.io.player import MESSAGE_READERS

from rigreplay.decoders.errors import UnsupportedFormatError
from rigreplay.decoders.formats import MCAP_ENCODINGS, CanFormat, format_of, is_log, manifest_path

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


def test_every_format_record_names_functions_that_exist_and_readers_python_can_has():
    """A format's facts are one record (formats.CAN_FORMATS): each function it names imports, each
    python-can reader it names is python-can's reader of that suffix, and every compiled reader
    module of fast_can is named by a record (none reached by a table elsewhere)."""
    import can

    from rigreplay.decoders import fast_can
    from rigreplay.decoders.formats import CAN_FORMATS

    fields = [f for f in CanFormat.__dataclass_fields__ if f in ("whole", "batches", "by_path", "completeness",
                                                                  "line_preamble", "unreadable")]
    named_modules = set()
    for base, spec in CAN_FORMATS.items():
        assert base in MESSAGE_READERS or base in MESSAGE_WRITERS, base
        for field in fields:
            ref = getattr(spec, field)
            if ref is not None:
                assert callable(spec.function(field)), (base, field)
                named_modules.add(ref.partition(":")[0])
        if spec.python_can_reader is not None:
            assert getattr(can, spec.python_can_reader) is MESSAGE_READERS[base], base
    parsers = {f"fast_can.{p.stem}" for p in Path(fast_can.__file__).parent.glob("*.py")
               if p.stem not in ("__init__", "common", "text_stream", "blf_containers", "blf_objects")}
    assert parsers <= named_modules, parsers - named_modules


def test_a_format_without_a_record_is_python_cans_alone():
    f = format_of("run.trc")
    assert f.can == CanFormat(".trc") and not f.can.compiled
    assert format_of("run.blf").can.compiled and format_of("run.asc.gz").gz
