"""Many logs, one answer: analyze every log (in parallel: local processes or a Dask cluster),
one summary row per event, a Markdown report, and a comparison .rrd.

- A job is ``batch_job(path, options)``: a plain, picklable function, so the same work runs
  in a ``ProcessPoolExecutor`` or on ``dask.distributed`` workers with identical results.
- A log that cannot be read is a row with its error, never the end of the batch.
- Re-running skips logs whose results are up to date. Each job returns the files it actually
  read (log, manifest, DBC, channel map, tire and rig files: ``Recording.inputs`` and the
  parameter files' sources); the cache entry of a log, keyed by its path and the options, stores
  their digests, and is a hit only while every one of them is unchanged. A broken entry is a
  miss. Errors are not cached (they are quick to find again, and the fix may be anywhere).
- Outputs are written atomically (`batch_outputs.py`), rows in a deterministic order (file, event).
"""
from __future__ import annotations

import glob
import os
import sys
import time
import dataclasses
from dataclasses import asdict, dataclass
from pathlib import Path

from ..decoders.notes import note
from .analysis.result import LogResult, LogStatus, UnreadLog
from .atomic import atomic_path, refuse_input_folder
from .batch_cache import JobResult, cache_entry, cached, store
from .batch_table import Row, error_row, event_rows
from .errors import NoLogsError


@dataclass(frozen=True)
class BatchOptions:
    """The files every log of a batch may fall back on (each log's own win), and the per-log .rrd folder."""
    tire: str | None = None
    rig: str | None = None
    dbc: str | None = None
    channels: str | None = None
    rrd_dir: str | None = None  # write per-log .rrd files here when set


def _glob(pattern: str) -> list[Path]:
    """The files a glob names; ``**`` by pathlib, which never follows a folder's link (glob.glob walks a loop for ever)."""
    if "**" not in pattern:
        return [Path(m) for m in glob.glob(pattern)]
    parts = Path(pattern).parts
    k = next(i for i, x in enumerate(parts) if glob.has_magic(x))
    root = Path(*parts[:k]) if k else Path(".")
    return [p for p in root.glob(str(Path(*parts[k:]))) if not any(x.startswith(".") for x in p.relative_to(root).parts)]


def expand(inputs: list[str], *, remote_cache: Path | None = None, urls: dict | None = None) -> list[Path]:
    """Files, folders (recursively: every file rigreplay can read, hidden ones — such as
    half-written outputs — left out), globs and URLs (fsspec; fetched into ``remote_cache``,
    ``urls`` then maps each local copy back to its URL) -> sorted logs, each file once (by its shortest path)."""
    from ..decoders.formats import is_log
    from .remote import is_url, list_logs, localize

    found: list[Path] = []
    for item in inputs:
        if is_url(item):
            for url in list_logs(item):
                found.append(localize(url, remote_cache))
                (urls if urls is not None else {})[str(found[-1])] = url
            continue
        matches = _glob(item) if glob.has_magic(item) else [Path(item)]
        if not matches:
            raise NoLogsError(item, "no file matches this glob")
        for m in matches:
            if m.is_dir():
                found += [p for p in _walk(m) if is_log(p) and not p.name.startswith(".")]
            elif not glob.has_magic(item) or is_log(m):
                found.append(m)  # named explicitly (a missing one becomes an error row)
    worst_first = sorted(found, key=lambda p: (p.is_symlink(), len(p.parts), str(p)), reverse=True)
    return sorted({os.path.realpath(p): p for p in worst_first}.values(), key=str)  # a file once: not a link, short


def _walk(folder: Path) -> list[Path]:
    """Every file under ``folder``; a subfolder it cannot read (permissions, gone meanwhile) is
    said in a warning, never skipped in silence (``Path.rglob`` does)."""
    out, unread = [], []
    for root, _, files in os.walk(folder, onerror=unread.append):
        out += [p for p in (Path(root) / f for f in files) if p.is_file()]
    for exc in unread:
        note(f"{exc.filename}: cannot be read ({exc.strerror}): its logs are not in this batch")
    return out


def rrd_names(paths: list[Path]) -> dict[str, str]:
    """Per-log .rrd file names, unique across folders: the path below the logs' common folder,
    separators and dots as underscores (rig_logs/a/t1.blf, rig_logs/b/t1.blf -> a_t1_blf.rrd, b_t1_blf.rrd)."""
    if not paths:
        return {}
    absolute = [p.resolve() for p in paths]
    root = Path(os.path.commonpath([str(a.parent) for a in absolute]))
    return {str(p): "_".join(a.relative_to(root).parts).replace(".", "_") + ".rrd" for p, a in zip(paths, absolute, strict=True)}


def analyze_for_batch(path: str, opt: BatchOptions):
    """(the Analysis or None, the JobResult) for one log: rows (one per event; one row when it
    has none or cannot be read), the files it read, and with ``opt.rrd_dir`` its .rrd's bytes
    (``run_batch`` writes them there)."""
    from ..decoders.formats import manifest_path
    from ..decoders.notes import attached
    from .batch_traces import traces_of
    from .errors import describe, user_errors
    from .logs import LogOptions, analyze_log

    p = Path(path)
    try:
        # a batch: each log's own tire and rig win, the flags are for logs that name none (logs.py)
        analysis = analyze_log(p, LogOptions(tire=opt.tire, rig=opt.rig, dbc=opt.dbc, channels=opt.channels,
                                             flags_win=False))
        rec, tire, rig = analysis.recording, analysis.tire, analysis.rig
        warned = "; ".join(analysis.warnings)
        rrd = _rrd_bytes(analysis) if opt.rrd_dir else None
    except user_errors() as exc:
        said = "; ".join(attached(exc)) or None  # what reading noticed before it stopped
        return None, JobResult((dataclasses.replace(error_row(p, LogStatus.ERROR, describe(exc)), warnings=said),), ())
    except Exception as exc:  # a bug must not end the batch either; the row says what happened
        return None, JobResult((error_row(p, LogStatus.INTERNAL_ERROR, f"{type(exc).__name__}: {exc}"),), ())
    # a manifest that appears later changes what the log means: its absence is an input too
    inputs = (*rec.inputs, str(manifest_path(p)), tire.source, rig.source)
    return analysis, JobResult(tuple(event_rows(str(p), analysis, warned or None)),
                               tuple(dict.fromkeys(str(Path(f).resolve()) for f in inputs)), rrd,
                               traces_of(str(p), analysis), analysis.summary())


def _rrd_bytes(analysis) -> bytes:
    """The log's .rrd, made in a private temporary file and returned: a worker (maybe on another
    machine) never writes into the batch's outputs."""
    import tempfile

    from .rerun_out.rrd_file import write_rrd

    with tempfile.TemporaryDirectory(prefix="rigreplay-rrd-") as tmp:
        path = Path(tmp) / "log.rrd"
        write_rrd(analysis, path)
        return path.read_bytes()


def batch_job(path: str, opt: BatchOptions) -> JobResult:
    """``analyze_for_batch`` without the Analysis (what a worker sends back)."""
    return analyze_for_batch(path, opt)[1]


# ---------------------------------------------------------------- running the jobs


def _die_with_parent(parent_pid: int) -> None:
    """A worker ends when the batch that started it is killed (even by SIGKILL): Linux's
    PR_SET_PDEATHSIG, and at once if the parent died before the worker got here; elsewhere the
    pool's own shutdown is all there is."""
    import contextlib
    import ctypes
    import signal
    import sys

    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError):
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:
        os._exit(1)


def _run_local(paths: list[Path], opt: BatchOptions, workers: int, on_done) -> dict[str, JobResult]:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    out: dict[str, JobResult] = {}
    workers = min(workers, len(paths))
    if workers <= 1:  # one log (or one worker asked for): nothing to run beside it, no worker to start
        for p in paths:
            out[str(p)] = batch_job(str(p), opt)
            on_done(p)
        return out
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_die_with_parent, initargs=(os.getpid(),)) as pool:
        futs = {pool.submit(batch_job, str(p), opt): p for p in paths}
        for f in as_completed(futs):
            p = futs[f]
            try:
                out[str(p)] = f.result()
            except Exception as exc:  # the worker itself died (e.g. out of memory)
                out[str(p)] = JobResult((error_row(p, LogStatus.INTERNAL_ERROR, f"worker failed: {type(exc).__name__}: {exc}"),), ())
            on_done(p)
    return out


def _run_dask(paths: list[Path], opt: BatchOptions, address, on_done) -> dict[str, JobResult]:
    from distributed import Client, as_completed

    client = address if isinstance(address, Client) else Client(address)
    # workers run elsewhere (another folder, another machine sharing the files): every path they
    # get is absolute; the rows keep the paths as the user wrote them
    as_given = {str(Path(v).resolve()): v for v in asdict(opt).values() if isinstance(v, str)}
    opt = _absolute(opt)
    try:
        futs = client.map(batch_job, [str(p.resolve()) for p in paths], [opt] * len(paths), pure=False)
        back = {f.key: p for f, p in zip(futs, paths, strict=True)}
        out: dict[str, JobResult] = {}
        for f in as_completed(futs):
            p = back[f.key]
            try:
                job = f.result()
                out[str(p)] = dataclasses.replace(job, rows=tuple(_as_typed(r, p, as_given) for r in job.rows))
            except Exception as exc:
                out[str(p)] = JobResult((error_row(p, LogStatus.INTERNAL_ERROR, f"worker failed: {type(exc).__name__}: {exc}"),), ())
            on_done(p)
        return out
    finally:
        if not isinstance(address, Client):
            client.close()


PATH_COLUMNS = ("tire_file", "rig_file")  # besides "file": the table's columns that name files


def _as_typed(row: Row, log: Path, typed: dict[str, str]) -> Row:
    """A worker's row with its paths as the user typed them, as a local run names them: the log's,
    and a parameter file's found from the log's folder or named by a flag (``typed``: absolute ->
    as typed)."""
    there, here = str(log.resolve().parent), str(log.parent)

    def back(v):
        if not isinstance(v, str):
            return v
        if v in typed:
            return typed[v]
        return here + v[len(there):] if v.startswith(there + os.sep) else v

    return dataclasses.replace(row, file=str(log), **{k: back(getattr(row, k)) for k in PATH_COLUMNS})


def _absolute(opt: BatchOptions) -> BatchOptions:
    from dataclasses import replace

    return replace(opt, **{k: str(Path(v).resolve()) for k, v in asdict(opt).items() if v is not None})


@dataclass(frozen=True)
class BatchResult:
    """A batch's table rows, its counts (analyzed, cached), output paths, phase times and logs."""
    rows: list[Row]
    analyzed: int
    skipped: int  # up to date in the cache
    outputs: dict[str, Path]
    seconds: tuple[float, float] = (0.0, 0.0)  # the analysis phase, the outputs phase (wall)
    logs: tuple[LogResult | UnreadLog, ...] = ()  # per log: its result (analyze --json's), or its error


def run_batch(inputs: list[str], out_dir: str | Path, *, opt: BatchOptions = BatchOptions(), workers: int = 1,
              scheduler=None, force: bool = False, progress: bool = True, tables_only: bool = False,
              spec=None) -> BatchResult:
    """Every log of ``inputs`` (files, folders searched recursively, globs, URLs) analyzed, in
    ``workers`` local processes or on a Dask ``scheduler`` (an address or a Client), with cached
    results reused unless ``force``; the outputs written to ``out_dir`` (``tables_only``: the
    tables and report.md, no figures: ``batch_outputs.write_outputs``).

    Returns the ``BatchResult`` (rows, counts, output paths); a log that cannot be read is a row
    with its error, never the end of the batch."""
    from tqdm import tqdm

    out_dir = Path(out_dir)
    out_abs = out_dir.resolve()
    # the batch's own outputs (summary.csv is a python-can format) are never inputs
    urls: dict[str, str] = {}  # local copy -> the URL a log was named by
    refuse_input_folder(out_dir, inputs)
    found = expand(inputs, remote_cache=out_dir / "remote", urls=urls)
    paths = [p for p in found if not p.resolve().is_relative_to(out_abs) or str(p) in urls]
    if not paths:  # nothing to do: an error, and nothing written
        raise NoLogsError(", ".join(inputs), f"every log found ({len(found)}) is inside the output folder (never an "
                                             "input): name another" if found else "no log found (an empty folder?)")
    cache_dir = out_dir / "cache"
    cache_dir.mkdir(parents=True, exist_ok=True)
    if incomplete(out_dir):
        print(f"warning: {out_dir}: an earlier batch here did not finish ({INCOMPLETE} marker): its outputs are "
              "replaced by this run's", file=sys.stderr)
    mark_incomplete(out_dir, len(paths))  # until the last output is in place (a killed batch leaves it)
    entries = {str(p): cache_entry(cache_dir, p, opt) for p in paths}
    names = rrd_names(paths)
    results: dict[str, JobResult] = {}
    todo = []
    for p in paths:
        hit = None if force else cached(entries[str(p)])
        if hit is not None and (not opt.rrd_dir or (Path(opt.rrd_dir) / names[str(p)]).exists()):
            results[str(p)] = hit
        else:
            todo.append(p)
    bar = tqdm(total=len(todo), unit="log", desc="analyzing", disable=not progress or not todo)
    t0 = time.perf_counter()

    def done(_p):
        bar.update(1)

    try:
        if todo:
            fresh = (_run_dask(todo, opt, scheduler, done) if scheduler is not None
                     else _run_local(todo, opt, workers, done))
            for path, job in fresh.items():
                results[path] = job
                if job.rrd is not None:  # every output is written here, by the client
                    with atomic_path(Path(opt.rrd_dir) / names[path]) as tmp:
                        tmp.write_bytes(job.rrd)
                store(entries[path], job)
    finally:
        bar.close()
    named = {str(p): urls.get(str(p), str(p)) for p in paths}  # a log by the name the user gave it
    rows = [dataclasses.replace(r, file=named[str(p)]) for p in paths for r in results[str(p)].rows]
    traces = [dataclasses.replace(t, file=named[str(p)]) for p in paths for t in results[str(p)].traces]
    logs = tuple(_log_of(results[str(p)], named[str(p)]) for p in paths)
    rows.sort(key=lambda r: (r.file, -1 if r.event is None else r.event))
    if spec is not None:  # a lab's criteria (spec.py): judged on every row, not cached with it
        from .spec import judge

        rows = [dataclasses.replace(r, **dict(zip(("spec", "spec_reason"), judge(spec, r), strict=True))) for r in rows]
    from .batch_outputs import write_outputs

    t1 = time.perf_counter()
    outputs = write_outputs(rows, out_dir, progress=progress, tables_only=tables_only, traces=traces)
    (out_dir / INCOMPLETE).unlink(missing_ok=True)
    return BatchResult(rows, len(todo), len(paths) - len(todo), outputs, (t1 - t0, time.perf_counter() - t1), logs)


def _log_of(job: JobResult, name: str) -> LogResult | UnreadLog:
    """The log's result under the name the user gave it; or what its error row says."""
    row = job.rows[0]
    if job.result is not None:
        return dataclasses.replace(job.result, file=name)
    return UnreadLog(name, LogStatus(row.status), row.error or "")


INCOMPLETE = "INCOMPLETE"  # in a batch folder whose batch has not finished (running, failed or killed)


def mark_incomplete(out_dir: Path, n_logs: int) -> None:
    """The marker a reader (and the next run) sees in a folder whose batch did not finish: each
    output in it is whole (written atomically) but the set may be an earlier run's or partial."""
    import datetime

    with atomic_path(out_dir / INCOMPLETE) as tmp:
        tmp.write_text(f"a batch of {n_logs} log(s) started here at {datetime.datetime.now().isoformat(timespec='seconds')} "
                       "and has not finished: the outputs in this folder may be partial or an earlier run's; run it "
                       "again to complete them\n")


def incomplete(out_dir: Path) -> str | None:
    """The marker's text where a batch folder is incomplete, else None."""
    path = Path(out_dir) / INCOMPLETE
    return path.read_text(errors="replace").strip() if path.is_file() else None


def default_workers() -> int:
    """Local worker processes by default: one a core, at most 8."""
    return max(1, min(os.cpu_count() or 1, 8))
