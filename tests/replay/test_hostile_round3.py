"""Hostile inputs, round three (issue 39), the classes fixed here: a proposed channel map never
overwrites what is read (the log, its DBC, the files its manifest names, or a link to one), and
a served viewer bound beyond this machine says so."""
from __future__ import annotations

import shutil

import pytest

from rigreplay.replay.cli import main

from ..conftest import SAMPLES


@pytest.fixture
def rig(tmp_path):
    for name in ("tire2_v10.blf", "tire2_v10.blf.manifest.json", "rig.dbc", "rig.toml"):
        shutil.copy(SAMPLES / name, tmp_path / name)
    (tmp_path / "tires").mkdir()
    shutil.copy(SAMPLES / "tires" / "tire2.toml", tmp_path / "tires" / "tire2.toml")
    return tmp_path


@pytest.mark.parametrize("target", ["tire2_v10.blf", "rig.dbc", "tires/tire2.toml", "rig.toml",
                                    "tire2_v10.blf.manifest.json", "link-to-the-dbc.toml"])
def test_propose_map_refuses_to_overwrite_an_input(rig, target, capsys):
    (rig / "link-to-the-dbc.toml").symlink_to(rig / "rig.dbc")
    before = {p: p.read_bytes() for p in rig.rglob("*") if p.is_file() and not p.is_symlink()}
    rc = main(["inspect", str(rig / "tire2_v10.blf"), "--propose-map", str(rig / target)])
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith("error: ") and "overwrite" in err and len(err.strip().splitlines()) == 1
    assert {p: p.read_bytes() for p in before} == before


def test_a_public_bind_is_said(capsys):
    from rigreplay.replay.rerun_out.sinks import warn_if_public

    warn_if_public("127.0.0.1")
    warn_if_public("::1")
    assert capsys.readouterr().err == ""
    warn_if_public("0.0.0.0")
    assert "served to the network" in capsys.readouterr().err


def test_an_inputs_control_characters_reach_the_terminal_as_text(capsys):
    assert main(["analyze", "/nonexistent/x\x1b[2J\x1b]0;owned\x07.blf"]) == 1
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\x07" not in err and "\\x1b[2J" in err and len(err.strip().splitlines()) == 1


def test_sinks_neutralise_formulas_and_markup():
    import polars as pl

    from rigreplay.replay.safe_text import for_markdown, for_spreadsheet, for_terminal

    f = for_spreadsheet(pl.DataFrame({"tire": ["=HYPERLINK(\"http://x\")", "+1", "-2.5", "ok", "@SUM(A1)"],
                                      "=bad": [1, 2, 3, 4, 5]}))
    assert f["tire"].to_list() == ["'=HYPERLINK(\"http://x\")", "+1", "-2.5", "ok", "'@SUM(A1)"]  # (numbers stay)
    assert f.columns == ["tire", "'=bad"]
    assert for_markdown("<script>alert(1)</script>|`x`") == "&lt;script&gt;alert(1)&lt;/script&gt;\\|\\`x\\`"
    assert for_terminal("a\tb\nc\rd\x1b[31m") == "a\tb\nc\rd\\x1b[31m"


def test_a_batch_writes_an_inputs_formula_and_markup_as_text(tmp_path):
    import tomllib

    import tomli_w

    doc = tomllib.loads((SAMPLES / "tires/tire2.toml").read_text())
    doc["name"] = "=cmd|'/C calc'!A0<script>x</script>"
    tire = tmp_path / "t.toml"
    tire.write_text(tomli_w.dumps(doc))
    out = tmp_path / "batch"
    log = tmp_path / "logs" / "run.blf"  # no manifest: the --tire file names the tire
    log.parent.mkdir()
    shutil.copy(SAMPLES / "tire2_v10.blf", log)
    assert main(["batch", str(log), "--tire", str(tire), "--rig", str(SAMPLES / "rig.toml"), "--dbc",
                 str(SAMPLES / "rig.dbc"), "-o", str(out), "--workers", "1", "--tables-only"]) == 0
    csv = (out / "summary.csv").read_text()
    assert "'=cmd" in csv and ",=cmd" not in csv
    report = (out / "report.md").read_text()
    assert "<script>" not in report and "&lt;script&gt;" in report


def test_simulate_beside_another_rigs_dbc_keeps_it_and_names_its_own(tmp_path, capsys):
    import json

    other = "VERSION \"someone else's rig\"\n"
    (tmp_path / "rig.dbc").write_text(other)
    log = tmp_path / "t.blf"
    assert main(["simulate", "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
                 "-o", str(log), "--v0-mps", "6"]) == 0
    assert (tmp_path / "rig.dbc").read_text() == other  # left as it was
    named = json.loads((tmp_path / "t.blf.manifest.json").read_text())["dbc"]
    assert named != "rig.dbc" and (tmp_path / named).read_text() == (SAMPLES / "rig.dbc").read_text()
    assert "a different rig.dbc" in capsys.readouterr().err
    assert main(["analyze", str(log)]) == 0  # the manifest names the DBC the log was written with


def test_deep_json_huge_numbers_and_undecodable_names_are_not_internal_errors(tmp_path, capsys):
    import os

    # a manifest nested beyond the parser's depth: one line naming it
    log = tmp_path / "deep.blf"
    shutil.copy(SAMPLES / "tire2_v10.blf", log)
    (tmp_path / "deep.blf.manifest.json").write_text("[" * 100000 + "]" * 100000)
    assert main(["analyze", str(log)]) == 1
    err = capsys.readouterr().err
    assert "internal error" not in err and "manifest" in err and len(err.strip().splitlines()) == 1
    # a log whose file name holds bytes that are not UTF-8, in a batch
    odd = os.fsdecode(b"run-\xff\xfe.blf")
    folder = tmp_path / "logs"
    folder.mkdir()
    shutil.copy(SAMPLES / "tire2_v10.blf", folder / odd)
    out = tmp_path / "batch"
    rc = main(["batch", str(folder), "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml"),
               "--dbc", str(SAMPLES / "rig.dbc"), "-o", str(out), "--workers", "1", "--tables-only"])
    err = capsys.readouterr().err
    assert rc == 0 and "internal error" not in err
    assert "run-\ufffd\ufffd.blf" in (out / "summary.csv").read_text()


def test_mcap_json_with_a_huge_integer_and_deep_nesting_is_read(tmp_path):
    import json

    from rigreplay.decoders.mcap_log import _json_frame

    bad: dict = {}
    docs = [json.dumps({"v": 1.5}).encode(), json.dumps({"v": 2 ** 70}).encode(), b"[" * 50000 + b"]" * 50000]
    frame = _json_frame([1, 2, 3], docs, "/x", bad)
    assert frame is not None and frame.height == 2 and bad["/x"][0] == 1  # the deep one skipped and counted
    assert frame["v"].to_list() == [1.5, float(2 ** 70)]


def test_url_credentials_are_redacted_in_what_is_shown_and_stored(capsys):
    from rigreplay.replay.batch_table import error_row, summary_frame
    from rigreplay.replay.safe_text import redact_urls

    url = "https://alice:s3cret@store.example/logs/t.blf?X-Amz-Credential=AKIA123&X-Amz-Signature=deadbeef&part=2"
    shown = redact_urls(url)
    assert "s3cret" not in shown and "deadbeef" not in shown and "AKIA123" not in shown
    assert shown == "https://alice:***@store.example/logs/t.blf?X-Amz-Credential=***&X-Amz-Signature=***&part=2"
    assert redact_urls("/plain/path.blf") == "/plain/path.blf"
    # an error line about it, and a batch row (the table behind summary.csv, the reports, comparison.rrd)
    assert main(["analyze", "s3x://alice:s3cret@nowhere.invalid/t.blf?sig=abc"]) != 0
    assert "s3cret" not in capsys.readouterr().err
    frame = summary_frame([error_row(url, "error", f"{url}: cannot be fetched")])
    assert "s3cret" not in frame.write_csv() and "deadbeef" not in frame.write_csv()


def test_a_batch_that_dies_leaves_its_folder_marked_incomplete(tmp_path, monkeypatch, capsys):
    from rigreplay.replay import batch_outputs

    out = tmp_path / "batch"
    args = ["batch", str(SAMPLES / "tire2_v10.blf"), "-o", str(out), "--workers", "1", "--tables-only"]

    def dies(*_a, **_k):
        raise OSError(28, "No space left on device", str(out / "summary.csv"))

    monkeypatch.setattr(batch_outputs, "write_outputs", dies)
    assert main(args) == 1
    assert "has not finished" in (out / "INCOMPLETE").read_text()
    monkeypatch.undo()
    capsys.readouterr()
    assert main(args) == 0
    assert "did not finish" in capsys.readouterr().err and not (out / "INCOMPLETE").exists()


def test_a_fetched_log_may_not_name_a_local_dbc(tmp_path):
    """A remote log's copy (its cache folder holds the mark) whose manifest names a DBC elsewhere on
    this machine: refused, the file never read (a local log's manifest still may)."""
    import json

    from rigreplay.decoders.errors import DecodeError
    from rigreplay.decoders.recording import open_recording
    from rigreplay.decoders.safe_io import REMOTE_MARK

    secret = tmp_path / "private" / "secret.dbc"
    secret.parent.mkdir()
    shutil.copy(SAMPLES / "rig.dbc", secret)
    cache = tmp_path / "cache"
    cache.mkdir()
    shutil.copy(SAMPLES / "tire2_v10.blf", cache / "t.blf")
    (cache / "t.blf.manifest.json").write_text(json.dumps({"dbc": str(secret)}))
    assert open_recording(cache / "t.blf").frame.height > 0  # a local log: the user's own files
    (cache / REMOTE_MARK).write_text("https://example.invalid/t.blf")
    with pytest.raises(DecodeError, match="reads only files beside it"):
        open_recording(cache / "t.blf")
    (cache / "t.blf.manifest.json").write_text(json.dumps({"dbc": "../private/secret.dbc"}))
    with pytest.raises(DecodeError, match="reads only files beside it"):
        open_recording(cache / "t.blf")


def test_a_file_a_log_names_is_never_quoted_and_system_files_are_refused(tmp_path, capsys):
    import json

    log = tmp_path / "t.blf"
    shutil.copy(SAMPLES / "tire2_v10.blf", log)
    (tmp_path / "private.dbc").write_text("API_TOKEN=hunter2-secret\n")
    for named in ("private.dbc", "/proc/self/environ"):
        (tmp_path / "t.blf.manifest.json").write_text(json.dumps({"dbc": named}))
        out = tmp_path / "batch"
        assert main(["batch", str(log), "-o", str(out), "--workers", "1", "--tables-only"]) == 2
        said = capsys.readouterr().err + (out / "summary.csv").read_text() + (out / "report.md").read_text()
        assert "hunter2" not in said and "PATH=" not in said and "HOME=" not in said
    assert main(["decode", str(log), "--dbc", str(tmp_path / "private.dbc"), "-o", str(tmp_path / "x.csv")]) == 1
    err = capsys.readouterr().err
    assert "hunter2" not in err and "line 1, column" in err


def test_an_output_name_near_the_file_systems_limit_is_written(tmp_path):
    from rigreplay.replay.atomic import atomic_path

    final = tmp_path / ("n" * 246 + ".rrd")  # 250 bytes: the limit is 255
    with atomic_path(final) as tmp:
        assert len(tmp.name.encode()) <= 255 and tmp.suffix == ".rrd"
        tmp.write_bytes(b"x")
    assert final.read_bytes() == b"x" and [p.name for p in tmp_path.iterdir()] == [final.name]


def test_a_candump_line_with_a_10_mb_payload_is_left_out_not_an_internal_error(tmp_path, capsys):
    log = tmp_path / "big.log"
    log.write_text("(1700000000.000000) can0 123#0102\n(1700000000.000500) can0 123#" + "AB" * 5_000_000
                   + "\n(1700000000.001000) can0 124#03\n")
    assert main(["inspect", str(log)]) == 0
    out, err = capsys.readouterr()
    assert "internal error" not in err and "0x123" in out and "0x124" in out


def test_a_blf_its_writer_never_closed_is_read_with_a_warning(tmp_path):
    import os
    import warnings

    import can

    from rigreplay.decoders.can_frames import read_frames

    path = tmp_path / "open.blf"
    w = can.BLFWriter(str(path))
    for i in range(5000):
        w.on_message_received(can.Message(timestamp=1.7e9 + i * 1e-3, arbitration_id=0x100, data=b"12345678"))
    w.file.flush()
    os.fsync(w.file.fileno())  # as a logger killed mid-test leaves it: the header never completed
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        frames = read_frames(path)
    assert 0 < frames.height < 5000
    assert any("never completed" in str(x.message) for x in got)
    w.file.close()


def test_a_mistyped_command_and_swapped_parameter_files_are_named(capsys):
    assert main(["analize", str(SAMPLES / "tire2_v10.blf")]) == 1
    assert "did you mean 'analyze'?" in capsys.readouterr().err
    assert main(["analyze", str(SAMPLES / "tire2_v10.blf"), "--tire", str(SAMPLES / "rig.toml"),
                 "--rig", str(SAMPLES / "tires/tire2.toml")]) == 1
    assert "this is a rig file" in capsys.readouterr().err


def test_every_missing_parameter_file_is_said_at_once(tmp_path, capsys):
    log = tmp_path / "t.blf"  # no manifest, no DBC beside it
    shutil.copy(SAMPLES / "tire2_v10.blf", log)
    assert main(["analyze", str(log)]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "a DBC" in err and "tire parameters" in err and "rig parameters" in err


def test_a_subfolder_batch_cannot_read_is_said_not_skipped(tmp_path, monkeypatch, capsys):
    """Issue #39.14: ``rglob`` skipped an unreadable folder in silence. (As root every folder reads:
    the refusal is made by os.scandir, as the kernel would for another user.)"""
    import os
    import shutil

    from rigreplay.replay.cli import main

    logs = tmp_path / "logs"
    (logs / "locked").mkdir(parents=True)
    for name in ("tire2_v10.blf", "tire2_v10.blf.manifest.json", "rig.dbc", "rig.toml"):
        shutil.copy(SAMPLES / name, logs / name)
    shutil.copytree(SAMPLES / "tires", logs / "tires")
    shutil.copy(SAMPLES / "tire1_v10.asc", logs / "locked" / "tire1_v10.asc")
    real = os.scandir

    def scandir(path="."):
        if str(path).endswith("locked"):
            raise PermissionError(13, "Permission denied", str(path))
        return real(path)

    monkeypatch.setattr(os, "scandir", scandir)
    code = main(["batch", str(logs), "-o", str(tmp_path / "out"), "--workers", "1", "--no-progress", "--tables-only"])
    err = capsys.readouterr().err
    assert "locked: cannot be read (Permission denied): its logs are not in this batch" in err
    assert code == 0  # the readable log analyzed
    import polars as pl

    assert pl.read_parquet(tmp_path / "out" / "summary.parquet")["file"].str.ends_with("tire2_v10.blf").all()


def test_a_dbc_other_than_the_manifests_is_said(tmp_path, capsys):
    """Issue #39.14: a DBC that decodes the log but is not the rig's (here the ring speed's scale 5 %
    off: it decodes, and v* - a growth rate - does not even move) is said; the manifest's own DBC,
    given by flag, is not."""
    other = tmp_path / "other.dbc"
    other.write_text((SAMPLES / "rig.dbc").read_text().replace("(0.002,0)", "(0.0021,0)"))
    log = str(SAMPLES / "tire2_v10.blf")
    assert main(["analyze", log, "--dbc", str(other)]) == 0
    assert "--dbc other.dbc is not the dbc its manifest names (rig.dbc, a different file)" in capsys.readouterr().err
    assert main(["analyze", log, "--dbc", str(SAMPLES / "rig.dbc")]) == 0
    assert "not the dbc its manifest names" not in capsys.readouterr().err


def test_a_parameter_files_values_are_never_quoted_in_an_error(tmp_path, capsys):
    """Issue #39.2: a tire file may be one a log's manifest named; an error names the key and the
    kind of value, never its text."""
    bad = tmp_path / "t.toml"
    bad.write_text((SAMPLES / "tires/tire2.toml").read_text().replace("radius_m = 0.27", 'radius_m = "tok-SECRET"')
                   .replace('kappa_rule = "uniform"', 'kappa_rule = "SECRET2"'))
    assert main(["analyze", str(SAMPLES / "tire2_v10.blf"), "--tire", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "radius_m" in err and "SECRET" not in err
