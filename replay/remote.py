"""Logs named by URL, read with fsspec (``file://``, ``s3://``, ``gcs://``, ``http(s)://``, ... —
whatever protocol fsspec has, with the matching extra such as ``s3fs`` installed).

A remote log is fetched once into a local cache (the readers — python-can, asammdf, numba —
need a file), with what travels beside it: its ``<log>.manifest.json`` and the tire, rig and
DBC files the manifest names (relative to the log, as on a local disk), in the same layout.
``file://`` URLs are used in place. Re-fetched only when the remote file's size or modification
time changes (fsspec's ``info``).
"""
from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path, PurePosixPath

from ..decoders.formats import MANIFEST_SUFFIX, is_log

URL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*://")
MANIFEST_FILES = ("tire_file", "rig_file", "dbc")  # manifest keys that name files beside the log
DEFAULT_CACHE = Path.home() / ".cache" / "rigreplay" / "remote"


def is_url(text: str) -> bool:
    return bool(URL.match(str(text)))


def _fs(url: str):
    import fsspec

    return fsspec.core.url_to_fs(url)


def list_logs(url: str) -> list[str]:
    """The log URLs under ``url`` (a folder, recursively) or ``url`` itself."""
    fs, path = _fs(url)
    protocol = url.split("://", 1)[0]
    if not fs.isdir(path):
        return [url]
    return sorted(f"{protocol}://{p.lstrip('/')}" if protocol != "file" else f"file://{p}"
                  for p in fs.find(path) if is_log(Path(p)) and not PurePosixPath(p).name.startswith("."))


def localize(url: str, cache_dir: Path | None = None) -> Path:
    """A local path for the log at ``url`` (fetched with its sidecars into ``cache_dir``, by
    default ~/.cache/rigreplay/remote; see module doc)."""
    cache_dir = DEFAULT_CACHE if cache_dir is None else cache_dir
    if url.startswith("file://"):
        return Path(url[len("file://"):])
    fs, path = _fs(url)
    info = fs.info(path)
    key = hashlib.sha1(f"{url}|{info.get('size')}|{info.get('mtime', info.get('LastModified'))}".encode()).hexdigest()
    folder = Path(cache_dir) / key[:16]
    local = folder / PurePosixPath(path).name
    if not local.exists():
        folder.mkdir(parents=True, exist_ok=True)
        _get(fs, path, local)
        manifest = path + MANIFEST_SUFFIX
        if fs.exists(manifest):
            _get(fs, manifest, Path(str(local) + MANIFEST_SUFFIX))
            doc = json.loads(Path(str(local) + MANIFEST_SUFFIX).read_text())
            parent = PurePosixPath(path).parent
            for k in MANIFEST_FILES:
                rel = doc.get(k)
                if isinstance(rel, str) and not PurePosixPath(rel).is_absolute() and ".." not in PurePosixPath(rel).parts:
                    src = str(parent / rel)
                    if fs.exists(src):
                        _get(fs, src, folder / rel)
    return local


def _get(fs, remote: str, local: Path) -> None:
    """Fetch to a temporary name, then rename: never a half-fetched file under the final name."""
    local.parent.mkdir(parents=True, exist_ok=True)
    tmp = local.with_name(f".{local.name}.part")
    fs.get(remote, str(tmp))
    tmp.replace(local)
