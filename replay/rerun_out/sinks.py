"""Where a recording stream goes: a file, a spawned viewer, a running viewer, or the web viewer.
One registry, one function each; every one gets the default blueprint."""
from __future__ import annotations

import shutil
import sys
import uuid
from pathlib import Path

import rerun as rr

APPLICATION_ID = "rigreplay"


def new_stream(source: str) -> rr.RecordingStream:
    """A stream whose recording id is stable for the same log (re-exports replace, not duplicate)."""
    rid = uuid.uuid5(uuid.NAMESPACE_URL, f"rigreplay:{Path(source).resolve()}")
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=rid, send_properties=True)
    rr.send_recording_name(Path(source).name, recording=stream)
    return stream


def viewer_executable() -> str | None:
    """The `rerun` viewer of the SDK in use: beside this Python (a venv's bin/, which need not be
    on PATH when rigreplay is run by its full path), else whatever PATH has."""
    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.exists() else shutil.which("rerun")


def to_spawned_viewer(stream, blueprint, **_) -> None:
    rr.spawn(recording=stream, default_blueprint=blueprint, executable_path=viewer_executable())


def to_running_viewer(stream, blueprint, *, url: str | None = None, **_) -> None:
    stream.connect_grpc(url, default_blueprint=blueprint)


def to_web_viewer(stream, blueprint, *, open_browser: bool = True, web_port: int | None = None,
                  grpc_port: int | None = None, **_) -> str:
    url = stream.serve_grpc(grpc_port=grpc_port, default_blueprint=blueprint)
    rr.serve_web_viewer(connect_to=url, open_browser=open_browser, web_port=web_port)
    return url


# (files: rrd_file.py, which also makes the write atomic)
SINKS = {"spawn": to_spawned_viewer, "connect": to_running_viewer, "serve-web": to_web_viewer}
