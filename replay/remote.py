"""Logs named by URL, read with fsspec (``file://``, ``s3://``, ``gcs://``, ``http(s)://``, ... —
whatever protocol fsspec has, with the matching extra installed: ``rigreplay[http]`` for http(s),
``s3fs`` for s3).

A remote log is fetched once into a local cache (the readers — python-can, asammdf, numba —
need a file), with what travels beside it: its ``<log>.manifest.json`` and the tire, rig and
DBC files the manifest (or an MCAP's metadata) names, in the same layout. A remote log reads
only files beside it: a name that is absolute, climbs out (``..``) or is another URL is not
fetched, and is struck from the local copy of the manifest (so nothing on this machine is read
in its place), with a warning. ``file://`` URLs are used in place. Re-fetched only when the
remote log's or its manifest's size or modification time changes (fsspec's ``info``).

Every network read has a timeout (``TIMEOUT_S``, 30 s; the CLI's ``--timeout``): a server that
accepts and never answers is an error after it, never a hang. What went wrong is said in words
(no such host, connection refused, no answer, HTTP status), not as fsspec's bare
``FileNotFoundError``.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path, PurePosixPath

from ..decoders.formats import MANIFEST_SUFFIX, is_log

URL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*://")
MANIFEST_FILES = ("tire_file", "rig_file", "dbc")  # manifest keys that name files beside the log
DEFAULT_CACHE = Path.home() / ".cache" / "rigreplay" / "remote"
TIMEOUT_S = 30.0  # connect and read timeout of every network read (``set_timeout``, --timeout)
TOTAL_S_PER_TIMEOUT = 20.0  # a whole fetch may take this many read timeouts, no more (10 min by default)
MAX_SIDECAR_BYTES = 16 << 20  # a manifest, tire, rig or DBC file beside a log (decoders/safe_io.py's limit)
# protocol -> the pip install that brings fsspec's implementation of it
EXTRAS = {"http": "'rigreplay[http]'", "https": "'rigreplay[http]'", "s3": "s3fs", "gcs": "gcsfs", "gs": "gcsfs"}


def set_timeout(seconds: float) -> None:
    """The connect and read timeout of every network read from now on."""
    global TIMEOUT_S
    TIMEOUT_S = float(seconds)


def is_url(text: str) -> bool:
    """Whether ``text`` names a URL (``scheme://...``), not a local path."""
    return bool(URL.match(str(text)))


def _timeout_options(protocol: str) -> dict:
    """fsspec storage options that bound each network read by ``TIMEOUT_S`` (per protocol)."""
    if protocol in ("http", "https"):
        import aiohttp

        return {"client_kwargs": {"timeout": aiohttp.ClientTimeout(total=None, sock_connect=TIMEOUT_S,
                                                                   sock_read=TIMEOUT_S)}}
    if protocol in ("s3", "s3a"):
        return {"config_kwargs": {"connect_timeout": TIMEOUT_S, "read_timeout": TIMEOUT_S}}
    if protocol in ("gcs", "gs"):
        return {"timeout": TIMEOUT_S}
    return {}


def _fs(url: str):
    import fsspec

    protocol = url.split("://", 1)[0].lower()
    try:
        return fsspec.core.url_to_fs(url, **_timeout_options(protocol))
    except ImportError as exc:  # fsspec knows the protocol but its implementation is not installed
        extra = EXTRAS.get(protocol)
        how = f": pip install {extra}" if extra else ""
        raise RemoteError(url, f"{protocol}:// URLs need packages that are not installed{how} ({exc})") from None


def explain(url: str, exc: BaseException) -> str:
    """What went wrong fetching ``url``, in words: the network failure behind fsspec's error."""
    import asyncio
    import errno
    import socket

    seen, e = [], exc
    while e is not None and e not in seen:
        seen.append(e)
        e = e.__cause__ or e.__context__
    names = {type(x).__name__ for x in seen}
    for x in seen:
        status = getattr(x, "status", None)
        if isinstance(status, int) and status >= 400:
            return f"the server answered HTTP {status} ({getattr(x, 'message', '') or 'error'})"
    if names & {"ClientConnectorDNSError"} or any(isinstance(x, socket.gaierror) for x in seen):
        return "no such host (its name does not resolve)"
    if any(isinstance(x, ConnectionRefusedError) for x in seen):
        return "connection refused (nothing listens at that host and port)"
    if any(isinstance(x, OSError) and x.errno in (errno.ENETUNREACH, errno.EHOSTUNREACH) for x in seen):
        return "the address is unreachable from this machine"
    if names & {"ServerTimeoutError", "ConnectionTimeoutError", "SocketTimeoutError", "ConnectTimeoutError",
                "ReadTimeoutError"} or any(isinstance(x, (TimeoutError, asyncio.TimeoutError)) for x in seen):
        return f"no answer within {TIMEOUT_S:g} s (the timeout; --timeout sets it)"
    if isinstance(exc, FileNotFoundError) and len(seen) == 1:
        return "no such file there"
    last = seen[-1]
    return f"{type(last).__name__}: {last}" if str(last) else type(last).__name__


def _call(url: str, what, *args):
    """``what(*args)``, any failure of the network or the store a ``RemoteError`` saying why."""
    try:
        return what(*args)
    except RemoteError:
        raise
    except Exception as exc:  # fsspec and its clients raise many kinds (aiohttp, botocore, OSError)
        raise RemoteError(url, f"cannot be fetched: {explain(url, exc)}") from None


def list_logs(url: str) -> list[str]:
    """The log URLs under ``url`` (a folder, recursively) or ``url`` itself."""
    fs, path = _fs(url)
    protocol = url.split("://", 1)[0]
    if is_log(Path(path.split("?", 1)[0])) or not _call(url, fs.isdir, path):
        return [url]

    def as_url(p: str) -> str:
        return p if is_url(p) else (f"file://{p}" if protocol == "file" else f"{protocol}://{p.lstrip('/')}")

    return sorted(as_url(p) for p in _call(url, fs.find, path)
                  if is_log(Path(p)) and not PurePosixPath(p).name.startswith("."))


def _parent(path: str) -> str:
    """The folder of a path in the store (a URL's too: ``PurePosixPath`` would fold ``http://``)."""
    return path.rsplit("/", 1)[0] if "/" in path else ""


# (the remote cache's mark and the rule of what a fetched log may name: decoders read them too)
from ..decoders.safe_io import REMOTE_MARK, beside, fetched_copy as fetched  # noqa: E402, F401  (this module's API)
from .errors import RemoteError


def localize(url: str, cache_dir: Path | None = None) -> Path:
    """A local path for the log at ``url`` (fetched with its sidecars into ``cache_dir``, by
    default ~/.cache/rigreplay/remote; see module doc)."""
    cache_dir = DEFAULT_CACHE if cache_dir is None else cache_dir
    if url.startswith("file://"):
        return Path(url[len("file://"):])
    fs, path = _fs(url)
    # a URL with a query string (a presigned one: its signature is the log's alone) is the log only:
    # its sidecars would need their own URLs (the files pass as --dbc, --tire, --rig)
    signed = "?" in path
    bare = path.split("?", 1)[0]
    sidecars = not signed and _sidecars(bare)
    stamps = [_call(url, fs.info, path)]
    if sidecars and _call(url, fs.exists, path + MANIFEST_SUFFIX):
        stamps.append(_call(url, fs.info, path + MANIFEST_SUFFIX))  # a changed manifest is fetched again too
    # the copy is the log's while its size, its time and its content tag (ETag, where the store
    # gives one: a log rewritten within the same second with the same size has another) are
    key = hashlib.sha1("|".join([url] + [f"{i.get('size')}|{i.get('mtime', i.get('LastModified'))}|"
                                         f"{i.get('ETag', i.get('etag', i.get('md5', '')))}"
                                         for i in stamps]).encode()).hexdigest()
    folder = Path(cache_dir) / key[:16]
    local = folder / PurePosixPath(path.split("?", 1)[0]).name
    if not local.exists():
        folder.mkdir(parents=True, exist_ok=True)
        from .safe_text import redact_urls

        (folder / REMOTE_MARK).write_text(redact_urls(url))  # a fetched log here: its metadata names only files beside it
        names = _fetch_manifest(url, fs, path, local) if sidecars else {}
        for rel in names.values():
            _fetch_sidecar(url, fs, f"{_parent(path)}/{rel}", folder / rel)
        _get(url, fs, path, local)  # the log last: its presence says the fetch is complete
        if not signed and not _sidecars(local.name):  # the metadata inside: the files it names
            for rel in _mcap_names(url, local).values():
                _fetch_sidecar(url, fs, f"{_parent(path)}/{rel}", folder / rel)
    return local


def _sidecars(name: str) -> bool:
    """Whether a log of this name has its metadata in a manifest beside it (formats.FAMILIES)."""
    from ..decoders.errors import UnsupportedFormatError
    from ..decoders.formats import format_of

    try:
        return format_of(name).metadata_in_sidecar
    except UnsupportedFormatError:
        return True


def _fetch_manifest(url: str, fs, path: str, local: Path) -> dict[str, str]:
    """Fetch the log's manifest (when it has one) beside ``local``, the names it gives that are not
    beside the log struck from the copy; returns the files to fetch (key -> relative name)."""
    from ..decoders.notes import note
    from ..decoders.safe_io import read_text_checked

    remote = path + MANIFEST_SUFFIX
    if not _call(url, fs.exists, remote):
        return {}
    side = Path(str(local) + MANIFEST_SUFFIX)
    _get(url, fs, remote, side, max_bytes=MAX_SIDECAR_BYTES)
    try:
        doc = json.loads(read_text_checked(side, what="manifest"))
    except ValueError:
        return {}  # the reader says what is wrong with it
    if not isinstance(doc, dict):
        return {}
    refused = {k: doc[k] for k in MANIFEST_FILES if k in doc and not beside(doc[k])}
    for k, v in refused.items():
        note(f"{url}: its manifest names {k} = {v!r}, not a file beside the log: not read (a remote log reads only "
             "files beside it)", UserWarning)
        del doc[k]
    if refused:
        from .serialise import dumps

        side.write_text(dumps(doc))
    return {k: doc[k] for k in MANIFEST_FILES if k in doc}


def _mcap_names(url: str, local: Path) -> dict[str, str]:
    """The files an MCAP's metadata names beside it (tire_file, rig_file, dbc)."""
    from ..decoders.mcap_log import iter_batches
    from ..decoders.notes import collecting, note

    meta: dict[str, str] = {}
    with collecting():  # damage is the reader's to report when the log is read
        try:
            for kind, item in iter_batches(local, topics=set()):
                if kind == "metadata":
                    meta.update(item[1])
        except Exception:  # a log that cannot be read says so when it is read, not here
            return {}
    out = {}
    for k in MANIFEST_FILES:
        if k in meta and beside(meta[k]):
            out[k] = meta[k]
        elif k in meta:
            note(f"{url}: its metadata names {k} = {meta[k]!r}, not a file beside the log: not fetched (a remote log "
                 "reads only files beside it)", UserWarning)
    return out


def _fetch_sidecar(url: str, fs, remote: str, local: Path) -> None:
    """A file named beside a remote log, when it is there and of a sidecar's size."""
    from ..decoders.notes import note

    if not _call(url, fs.exists, remote):
        return
    size = _call(url, fs.info, remote).get("size")
    if size is not None and size > MAX_SIDECAR_BYTES:
        note(f"{remote}: {size} bytes, more than a file beside a log may have: not fetched", UserWarning)
        return
    _get(url, fs, remote, local, max_bytes=MAX_SIDECAR_BYTES)


def _get(url: str, fs, remote: str, local: Path, *, max_bytes: int | None = None) -> None:
    """Fetch to a temporary name of its own (two fetches of one URL at once do not collide), then
    rename: never a half-fetched file under the final name. The bytes are counted as they arrive,
    after any transfer encoding is undone (a gzip-served file is held to ``max_bytes`` decoded), and
    the whole fetch has a deadline (``TOTAL_S_PER_TIMEOUT`` x the read timeout: a server that sends a
    few bytes every few seconds never times a read out, and would hold the command for ever): the
    copy runs in a thread that is waited for that long at most, then told to stop."""
    import tempfile
    import threading

    local.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{local.name[:100]}.", suffix=".part", dir=local.parent)
    tmp = Path(name)
    total_s = TOTAL_S_PER_TIMEOUT * TIMEOUT_S
    stop, state = threading.Event(), {"n": 0, "error": None}

    def copy():
        try:
            with os.fdopen(fd, "wb") as dst, _call(url, fs.open, remote, "rb") as src:
                while not stop.is_set() and (chunk := _call(url, src.read, 1 << 16)):
                    state["n"] += len(chunk)
                    if max_bytes is not None and state["n"] > max_bytes:
                        raise RemoteError(url, f"{remote}: more than the {max_bytes >> 20} MB a file beside a log may "
                                               "have (as decoded): not fetched")
                    dst.write(chunk)
        except BaseException as exc:  # (said by the caller, in its thread)
            state["error"] = exc

    worker = threading.Thread(target=copy, daemon=True, name=f"fetch {remote}")
    try:
        worker.start()
        worker.join(total_s)
        if worker.is_alive():
            stop.set()
            raise RemoteError(url, f"cannot be fetched: not complete within {total_s:g} s ({state['n']} bytes so far; "
                                   f"--timeout {TIMEOUT_S:g} s a read, {TOTAL_S_PER_TIMEOUT:g} x that the whole fetch)")
        if state["error"] is not None:
            raise state["error"]
        tmp.replace(local)
    finally:
        tmp.unlink(missing_ok=True)
