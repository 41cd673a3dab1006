"""Logs by http(s) URL against a local server (127.0.0.1 only, in a thread): the log is fetched
with its manifest and every file it names (``http://`` survives as a URL, never folded into
``http:/``), an MCAP with the files its metadata names, a remote manifest's absolute paths are
never read, and each network failure says what it is — no such host, refused, no answer within
``--timeout`` (a server that accepts and never answers), an HTTP status — instead of hanging or
fsspec's bare ``FileNotFoundError``."""
from __future__ import annotations

import contextlib
import functools
import json
import shutil
import socket
import threading
import time
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import pytest

from rigreplay.replay.cli import main

from .conftest import SAMPLES

pytest.importorskip("aiohttp")  # the http extra (pyproject: rigreplay[http]); `make setup` installs it

FILES = ("tire2_v10.blf", "tire2_v10.blf.manifest.json", "tire2_v10.mcap", "rig.dbc", "rig.toml", "tires/tire2.toml")


class Quiet(SimpleHTTPRequestHandler):
    def log_message(self, *args):  # no request lines on the test's stderr
        pass


class QuietServer(ThreadingHTTPServer):
    def handle_error(self, request, client_address):  # a client that hung up early (a HEAD, then a GET)
        pass


@contextlib.contextmanager
def serving(folder):
    """An http server for ``folder`` on 127.0.0.1 (a free port), in a thread; yields its base URL."""
    server = QuietServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


@contextlib.contextmanager
def silent_server():
    """A socket on 127.0.0.1 that accepts connections and never answers (for at most 30 s)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(16)
    sock.settimeout(0.2)
    stop, held = threading.Event(), []

    def accept():
        deadline = time.monotonic() + 30
        while not stop.is_set() and time.monotonic() < deadline:
            with contextlib.suppress(OSError):
                held.append(sock.accept()[0])

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{sock.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        for c in held:
            c.close()
        sock.close()


@pytest.fixture()
def site(tmp_path, monkeypatch):
    root = tmp_path / "site"
    for name in FILES:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(SAMPLES / name, root / name)
    monkeypatch.setattr("rigreplay.replay.remote.DEFAULT_CACHE", tmp_path / "cache")
    with serving(root) as url:
        yield root, url


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def fetched(tmp_path):
    return sorted(str(p.relative_to(next((tmp_path / "cache").iterdir()))) for p in (tmp_path / "cache").rglob("*")
                  if p.is_file() and p.name != ".fetched-from")  # (the folder's own mark: remote.REMOTE_MARK)


@pytest.mark.slow
def test_10_an_http_log_is_fetched_with_its_manifest_dbc_tire_and_rig(site, tmp_path, capsys):
    _, url = site
    rc, out, err = run(capsys, "analyze", f"{url}/tire2_v10.blf", "--json")
    assert rc == 0, err
    assert json.loads(out)["tire"] == "tire2"
    assert fetched(tmp_path) == ["rig.dbc", "rig.toml", "tire2_v10.blf", "tire2_v10.blf.manifest.json",
                                 "tires/tire2.toml"]


@pytest.mark.slow
def test_10_an_http_mcap_brings_the_tire_and_rig_files_its_metadata_names(site, tmp_path, capsys):
    _, url = site
    rc, out, err = run(capsys, "analyze", f"{url}/tire2_v10.mcap", "--json")
    assert rc == 0, err
    assert json.loads(out)["tire"] == "tire2" and "tires/tire2.toml" in fetched(tmp_path)


@pytest.mark.slow
def test_10_decode_and_batch_read_http_logs(site, tmp_path, capsys):
    _, url = site
    rc, out, err = run(capsys, "decode", f"{url}/tire2_v10.blf", "-o", str(tmp_path / "x.parquet"))
    assert rc == 0 and "6615 samples" in out, err
    rc, out, err = run(capsys, "batch", f"{url}/tire2_v10.blf", "-o", str(tmp_path / "b"), "--no-progress", "--json",
                       "--workers", "1", "--tables-only")
    assert rc == 0 and json.loads(out)["rows"][0]["file"] == f"{url}/tire2_v10.blf", err
    assert json.loads(out)["logs"][0]["file"] == f"{url}/tire2_v10.blf"  # the name the user gave, not the local copy


@pytest.mark.slow
def test_11_a_remote_manifest_naming_local_absolute_paths_reads_none_of_them(site, tmp_path, capsys):
    root, url = site
    secret = tmp_path / "secret.toml"
    secret.write_text((SAMPLES / "tires/tire2.toml").read_text().replace('name = "tire2"', 'name = "SECRET"'))
    doc = json.loads((root / "tire2_v10.blf.manifest.json").read_text())
    (root / "tire2_v10.blf.manifest.json").write_text(json.dumps(doc | {"tire_file": str(secret)}))
    rc, out, err = run(capsys, "analyze", f"{url}/tire2_v10.blf", "--json")
    assert rc == 1 and "SECRET" not in out and "not a file beside the log" in err
    assert "no tire parameters" in err  # the struck tire_file: nothing local stands in for it
    rc, out, err = run(capsys, "analyze", f"{url}/tire2_v10.blf", "--json", "--tire", str(SAMPLES / "tires/tire2.toml"))
    assert rc == 0 and json.loads(out)["tire"] == "tire2", err
    shutil.copy(SAMPLES / "rig.dbc", tmp_path / "rig.dbc")  # a DBC outside the site, where '..' would lead
    (root / "tire2_v10.blf.manifest.json").write_text(json.dumps(doc | {"dbc": "../rig.dbc"}))
    rc, out, err = run(capsys, "analyze", f"{url}/tire2_v10.blf", "--json")
    assert rc == 1 and "not a file beside the log" in err and "needs a DBC" in err, err


@pytest.mark.slow
def test_3_a_server_that_accepts_and_never_answers_times_out(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("rigreplay.replay.remote.DEFAULT_CACHE", tmp_path / "cache")
    with silent_server() as url:
        t0 = time.monotonic()
        rc, _, err = run(capsys, "analyze", f"{url}/x.blf", "--timeout", "1")
        took = time.monotonic() - t0
    assert rc == 1 and "no answer within 1 s" in err and took < 20, err


@pytest.mark.slow
def test_10_a_refused_port_a_missing_file_and_a_missing_host_say_which(tmp_path, capsys, monkeypatch, site):
    _, url = site
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    rc, _, err = run(capsys, "analyze", f"http://127.0.0.1:{port}/x.blf", "--timeout", "5")
    assert rc == 1 and "connection refused" in err, err
    rc, _, err = run(capsys, "analyze", f"{url}/nope.blf")
    assert rc == 1 and "HTTP 404" in err, err
    import errno

    from rigreplay.replay.remote import explain

    for cause, said in ((socket.gaierror(-2, "Name or service not known"), "no such host"),
                        (OSError(errno.ENETUNREACH, "Network is unreachable"), "unreachable")):
        try:
            try:
                raise cause
            except OSError as exc:
                raise FileNotFoundError("http://example.invalid/x.blf") from exc
        except FileNotFoundError as exc:
            assert said in explain("http://example.invalid/x.blf", exc)


@pytest.mark.slow
def test_10_without_the_http_extra_the_error_names_it(tmp_path, capsys, monkeypatch):
    import fsspec

    def missing(url, **kw):
        raise ImportError('HTTPFileSystem requires "requests" and "aiohttp" to be installed')

    monkeypatch.setattr(fsspec.core, "url_to_fs", missing)
    rc, _, err = run(capsys, "analyze", "https://127.0.0.1:1/x.blf")
    assert rc == 1 and "pip install 'rigreplay[http]'" in err, err


class Trickle(Quiet):
    """Serves every file 256 bytes at a time, 0.1 s apart: no read ever times out."""

    def copyfile(self, source, outputfile):
        while chunk := source.read(256):
            outputfile.write(chunk)
            outputfile.flush()
            time.sleep(0.1)


@pytest.mark.slow
def test_a_fetch_that_never_ends_has_a_total_deadline(tmp_path, capsys):
    folder = tmp_path / "served"
    folder.mkdir()
    shutil.copy(SAMPLES / "tire2_v10.blf", folder / "t.blf")
    server = QuietServer(("127.0.0.1", 0), functools.partial(Trickle, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        t0 = time.monotonic()
        rc = main(["analyze", f"http://127.0.0.1:{server.server_address[1]}/t.blf", "--timeout", "0.25",
                   "--dbc", str(SAMPLES / "rig.dbc"), "--tire", str(SAMPLES / "tires/tire2.toml"),
                   "--rig", str(SAMPLES / "rig.toml")])
        took = time.monotonic() - t0
    finally:
        server.shutdown()
        server.server_close()
    err = capsys.readouterr().err
    assert rc == 1 and "not complete within 5 s" in err and len(err.strip().splitlines()) == 1
    assert took < 30


def test_a_presigned_url_with_a_query_string_is_read_and_its_signature_never_shown(tmp_path, capsys):
    folder = tmp_path / "served"
    folder.mkdir()
    shutil.copy(SAMPLES / "tire2_v10.blf", folder / "t.blf")
    with serving(folder) as base:
        url = f"{base}/t.blf?X-Amz-Credential=AKIAEXAMPLE&X-Amz-Signature=0123abcd&X-Amz-Expires=60"
        assert main(["analyze", url, "--dbc", str(SAMPLES / "rig.dbc"), "--tire", str(SAMPLES / "tires/tire2.toml"),
                     "--rig", str(SAMPLES / "rig.toml")]) == 0
        out = tmp_path / "batch"
        assert main(["batch", url, "-o", str(out), "--workers", "1", "--tables-only", "--dbc", str(SAMPLES / "rig.dbc"),
                     "--tire", str(SAMPLES / "tires/tire2.toml"), "--rig", str(SAMPLES / "rig.toml")]) == 0
    said = capsys.readouterr()
    written = (out / "summary.csv").read_text() + (out / "report.md").read_text()
    assert "measured" in said.out and "X-Amz-Signature=***" in written
    assert "0123abcd" not in said.out + said.err + written and "AKIAEXAMPLE" not in said.out + said.err + written
