"""A batch's cache: what one log's job gives back (``JobResult``: its rows, the files it read,
its .rrd, traces and result), kept as JSON under a key of the log's absolute path, the options
and ``VERSION``, and used again while every file it was made from is unchanged (their SHA-256)."""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

from .analysis.result import LogResult
from .atomic import atomic_path
from .batch_table import Row, row_of
from .errors import ReplayError
from .batch_traces import EventTrace, from_plain, to_plain
from .serialise import dumps, plain, typed

VERSION = "4"  # bump when results change meaning: invalidates every cached result


@dataclass(frozen=True)
class JobResult:
    """What one log's job gives back: its table rows, the files it read, its .rrd, traces and result."""
    rows: tuple[Row, ...]
    inputs: tuple[str, ...]  # the files the job read; empty when it failed (not cached)
    rrd: bytes | None = None  # the log's .rrd when asked for: the client writes it (workers write nothing)
    traces: tuple[EventTrace, ...] = ()  # each event's series: the comparison's overlays
    result: LogResult | None = None  # the log's result (what analyze --json prints); None: unread


def file_digest(path: str) -> str | None:
    """The SHA-256 of a file's bytes (hex); None when it is not a file (a manifest not there)."""
    p = Path(path)
    if not p.is_file():
        return None
    return hashlib.sha256(p.read_bytes()).hexdigest()


def cache_entry(cache_dir: Path, path: Path, opt) -> Path:
    """Where a log's cached result lives: keyed by its absolute path, the options (``opt``: the
    batch's ``BatchOptions``; where the .rrd files go is not part of the key, whether there are) and
    the version."""
    opts = {k: v for k, v in asdict(opt).items() if k != "rrd_dir"} | {"rrd": bool(opt.rrd_dir)}
    key = json.dumps([str(path.resolve()), opts, VERSION], sort_keys=True)
    return cache_dir / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.json"


def cached(entry: Path) -> JobResult | None:
    """The cached rows and traces while every file they were made from is unchanged; None
    otherwise (a missing, broken or stale entry is a miss)."""
    try:
        doc = json.loads(entry.read_text())
        if all(file_digest(f) == d for f, d in doc["inputs"].items()):
            return JobResult(tuple(row_of(r) for r in doc["rows"]), tuple(doc["inputs"]), None,
                             tuple(from_plain(t) for t in doc["traces"]),
                             None if doc["result"] is None else typed(LogResult, doc["result"]))
    except (OSError, ValueError, KeyError, TypeError, AttributeError, ReplayError):  # (ReplayError: another schema's)
        pass
    return None


def store(entry: Path, job: JobResult) -> None:
    """The job's rows, traces and result cached, with the digests of the files it read."""
    if not job.inputs:
        return
    doc = {"inputs": {f: file_digest(f) for f in job.inputs}, "rows": plain(job.rows),
           "traces": [to_plain(t) for t in job.traces], "result": plain(job.result)}
    with atomic_path(entry) as tmp:
        tmp.write_text(dumps(doc, indent=None))
