"""One way to open and analyze a log (replay/logs.py): notes on the Recording, kept apart
between threads; the one rule for flags against the log's own files."""
from __future__ import annotations

import warnings
from concurrent.futures import ThreadPoolExecutor

import pytest

from rigreplay.replay.logs import LogOptions, analyze_log, open_log

from ..conftest import SAMPLES

CUT = SAMPLES / "tire2_truncated.blf"
CLEAN = SAMPLES / "tire1_v10.asc"


def test_notes_travel_on_the_recording_not_as_warnings():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = open_log(CUT).recording()
    assert any("breaks off" in n or "cut" in n or "truncat" in n for n in rec.notes), rec.notes
    assert [str(w.message) for w in caught if str(w.message) in rec.notes] == []  # not issued again
    a = analyze_log(rec)
    assert a.warnings == list(rec.notes)


def test_threads_keep_their_logs_notes_apart():
    """A threaded Dask worker analyzes logs side by side: each Recording has its own notes only."""
    want_cut = set(open_log(CUT).recording().notes)
    want_clean = set(open_log(CLEAN).recording().notes)
    assert want_cut and want_cut.isdisjoint(want_clean)
    with ThreadPoolExecutor(4) as pool:
        recs = list(pool.map(lambda p: open_log(p).recording(), [CUT, CLEAN] * 4))
    for r in recs:
        assert set(r.notes) == (want_cut if r.path == str(CUT) else want_clean)


@pytest.mark.slow
def test_the_flags_win_for_one_log_and_the_logs_own_files_in_a_batch():
    other = SAMPLES / "tires/tire_stiff.toml"
    log = SAMPLES / "tire2_v10.blf"  # its manifest names tire2
    assert analyze_log(log, LogOptions(tire=other, flags_win=True)).tire.name == "tire_stiff"
    assert analyze_log(log, LogOptions(tire=other, flags_win=False)).tire.name == "tire2"


def test_a_fetched_log_reads_only_files_beside_it(tmp_path):
    """A log copied from a URL (its cache folder marked by replay/remote.py) whose metadata names
    an absolute path: refused, where a local log may name one."""
    import json
    import shutil

    import pytest

    from rigreplay.models.errors import RigreplayError
    from rigreplay.replay.remote import REMOTE_MARK

    for name in ("tire2_v10.blf", "rig.dbc", "rig.toml"):
        shutil.copy(SAMPLES / name, tmp_path / name)
    meta = {"tire_file": str((SAMPLES / "tires/tire2.toml").resolve()), "rig_file": "rig.toml", "dbc": "rig.dbc"}
    (tmp_path / "tire2_v10.blf.manifest.json").write_text(json.dumps(meta))
    assert analyze_log(tmp_path / "tire2_v10.blf", LogOptions(flags_win=False)).tire.name == "tire2"
    (tmp_path / REMOTE_MARK).write_text("https://example.invalid/tire2_v10.blf")
    with pytest.raises(RigreplayError, match="not a file beside the log"):
        analyze_log(tmp_path / "tire2_v10.blf", LogOptions(flags_win=False))
